"""Module ``__getattr__`` (PEP 562) for packages that re-export names on first use.

``import carpus`` (and ``import carpus.muscles``, ...) then loads only the modules it
needs: numba, scipy and matplotlib load when a kernel, a solver or a figure is first used.

A package lists its public names once, as imports under ``if TYPE_CHECKING:`` (which type
checkers and editors read), with its ``__all__`` in the same block; :func:`lazy_exports`
reads that block from the package's source on the first attribute that is not yet
defined, and imports the name's module then. Asking for ``__all__`` (``from carpus
import *``, pdoc building the API reference) imports every public name.

A public name must not be the name of one of the package's own submodules: importing the
submodule would rebind the attribute to the module (``carpus.geometry.kinematics`` and
``carpus.emg.forward`` are such names, so those two packages import them eagerly).
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from pathlib import Path

__all__ = ["exports_of", "lazy_exports"]


def exports_of(package: str, source: str | Path) -> dict[str, tuple[str, str | None]]:
    """The names that ``package`` imports under ``if TYPE_CHECKING:`` in ``source``.

    Returns
    -------
    dict
        Public name -> (module, attribute); the attribute is None when the name is a
        submodule of the package itself (``from carpus import emg``).
    """
    return _parse(package, source)[0]


def _parse(package: str, source: str | Path) -> tuple[dict[str, tuple[str, str | None]], list[str]]:
    """(:func:`exports_of`, the ``__all__`` list) of the ``if TYPE_CHECKING:`` block."""
    import ast

    tree = ast.parse(Path(source).read_text(encoding="utf-8"))
    found: dict[str, tuple[str, str | None]] = {}
    public: list[str] = []
    for node in tree.body:
        if not (isinstance(node, ast.If) and isinstance(node.test, ast.Name)
                and node.test.id == "TYPE_CHECKING"):
            continue
        for imp in node.body:
            if (isinstance(imp, ast.Assign) and len(imp.targets) == 1
                    and getattr(imp.targets[0], "id", None) == "__all__"):
                public = list(ast.literal_eval(imp.value))
            if not (isinstance(imp, ast.ImportFrom) and imp.module and imp.level == 0):
                continue
            for alias in imp.names:
                name = alias.asname or alias.name
                if imp.module == package:
                    found[name] = (f"{package}.{alias.name}", None)
                else:
                    found[name] = (imp.module, alias.name)
    return found, public


def lazy_exports(package: str, namespace: dict[str, object]
                 ) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``, from its ``if TYPE_CHECKING:`` imports.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    namespace : dict
        The package's ``globals()`` (its ``__file__`` is read once, on the first
        attribute look-up that misses); an imported name is stored there, so that later
        look-ups are plain attribute reads.

    Returns
    -------
    __getattr__, __dir__ : callables
        For the package's module-level ``__getattr__`` and ``__dir__``. Any other
        submodule of the package is imported on first attribute access too
        (``carpus.dynamics.gravity`` after ``import carpus.dynamics``).
    """
    table: dict[str, tuple[str, str | None]] = {}
    public: list[str] = []

    def where() -> dict[str, tuple[str, str | None]]:
        if not table:
            found, names = _parse(package, str(namespace["__file__"]))
            table.update(found)
            public.extend(names)
        return table

    def __getattr__(name: str) -> object:
        if name == "__all__":  # every public name, imported (star imports, pdoc)
            where()
            for n in public:
                if n not in namespace:
                    __getattr__(n)
            namespace["__all__"] = list(public)
            return namespace["__all__"]
        if name.startswith("__"):
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module, attribute = where().get(name, (f"{package}.{name}", None))
        if attribute is None and importlib.util.find_spec(module) is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        loaded = importlib.import_module(module)
        value = loaded if attribute is None else getattr(loaded, attribute)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(where()) | {"__all__"})

    return __getattr__, __dir__
