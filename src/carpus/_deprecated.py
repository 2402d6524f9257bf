"""Old public names that still import, with a :class:`DeprecationWarning` (PEP 562).

Issue 14 gave the public records one grammar: ``*Settings`` for settings, ``*Result`` for
results, ``*Solver`` for solvers. A renamed class stays importable under its old name from
where it was::

    __getattr__ = renamed(__name__, {"Simulation": "SimulationResult"})

and, in a package whose ``__getattr__`` is already :func:`carpus._lazy.lazy_exports`'s,
as the fallback of a name the package does not export::

    _lazy_getattr, __dir__ = lazy_exports(__name__, globals())
    __getattr__ = renamed(__name__, {...}, fallback=_lazy_getattr)

The old names are not in ``__all__`` or ``dir()``.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable, Mapping

#: Why the names changed (the end of every warning).
REASON = "issue 14: settings are named *Settings, results *Result, solvers *Solver"


def renamed(module: str, names: Mapping[str, str], *,
            fallback: Callable[[str], object] | None = None) -> Callable[[str], object]:
    """A module ``__getattr__`` that maps each old name to its new one, with a warning.

    Parameters
    ----------
    module : str
        The module's ``__name__``; the new names are looked up on it (so a lazy package
        imports the class on first use).
    names : mapping of str to str
        Old name -> new name.
    fallback : callable, optional
        The module's own ``__getattr__``, tried first (a lazy package's exports).

    Returns
    -------
    callable
        ``__getattr__(name)``: the new class for an old name, after a
        :class:`DeprecationWarning` naming both; otherwise ``fallback(name)``, or
        :class:`AttributeError`.
    """
    table = dict(names)

    def __getattr__(name: str) -> object:
        if fallback is not None and name not in table:
            return fallback(name)
        new = table.get(name)
        if new is None:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        warnings.warn(f"{module}.{name} is deprecated; use {new} ({REASON})",
                      DeprecationWarning, stacklevel=2)
        return getattr(sys.modules[module], new)

    return __getattr__
