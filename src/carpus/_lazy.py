"""Module ``__getattr__`` (PEP 562) for packages that re-export names on first use.

``import carpus`` (and ``import carpus.muscles``, ...) then loads only the modules it
needs: numba, scipy and matplotlib load when a kernel, a solver or a figure is first used.
A package's public name must not be the name of one of its own submodules: importing the
submodule would rebind the attribute to the module (``carpus.geometry.kinematics`` and
``carpus.emg.forward`` are such names, so those two packages import them eagerly).
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Iterable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, Iterable[str]], namespace: dict[str, object]
                 ) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to iterable of str
        Module (absolute name) -> the public names it defines. A module listed with the
        name ``"*"`` is itself the public name (its last dotted part): ``{"carpus.emg":
        ("*",)}`` makes ``carpus.emg`` an attribute of ``carpus``.
    namespace : dict
        The package's ``globals()``; a name is stored there once imported, so that later
        look-ups are plain attribute reads.

    Returns
    -------
    __getattr__, __dir__ : callables
        For the package's module-level ``__getattr__`` and ``__dir__``. Any other
        submodule of the package is imported on first attribute access too
        (``carpus.dynamics.gravity`` after ``import carpus.dynamics``).
    """
    where: dict[str, str] = {}
    for module, names in exports.items():
        for name in names:
            where[module.rpartition(".")[2] if name == "*" else name] = module

    def __getattr__(name: str) -> object:
        module = where.get(name)
        if module is None:
            sub = f"{package}.{name}"
            if name.startswith("__") or importlib.util.find_spec(sub) is None:
                raise AttributeError(f"module {package!r} has no attribute {name!r}")
            module = sub
        loaded = importlib.import_module(module)
        value = loaded if module == f"{package}.{name}" else getattr(loaded, name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(where))

    return __getattr__, __dir__
