"""Display objects: compute once, then ``.plot(ax=None)`` (scikit-learn style)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._lazy import lazy_exports

#: Module -> the public names it defines, imported on first use (PEP 562).
_EXPORTS: dict[str, tuple[str, ...]] = {
    "carpus.plot.moment_arms": ("MomentArmDisplay",),
    "carpus.plot.static_opt": ("StaticOptimizationDisplay",),
    "carpus.plot.tremor": ("TremorDisplay",),
}

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

if TYPE_CHECKING:
    from carpus.plot.moment_arms import MomentArmDisplay
    from carpus.plot.static_opt import StaticOptimizationDisplay
    from carpus.plot.tremor import TremorDisplay

__all__ = ["MomentArmDisplay", "StaticOptimizationDisplay", "TremorDisplay"]
