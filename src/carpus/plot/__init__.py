"""Display objects: compute once, then ``.plot(ax=None)`` (scikit-learn style)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._lazy import lazy_exports

#: The public names are imported on first use (PEP 562), from the modules that the
#: ``if TYPE_CHECKING:`` imports below name.
__getattr__, __dir__ = lazy_exports(__name__, globals())

if TYPE_CHECKING:
    from carpus.plot.moment_arms import MomentArmDisplay
    from carpus.plot.static_opt import StaticOptimizationDisplay
    from carpus.plot.tremor import TremorDisplay

    __all__ = ["MomentArmDisplay", "StaticOptimizationDisplay", "TremorDisplay"]
