"""Display objects: compute once, then ``.plot(ax=None)`` (scikit-learn style)."""

from carpus.plot.moment_arms import MomentArmDisplay
from carpus.plot.static_opt import StaticOptimizationDisplay
from carpus.plot.tremor import TremorDisplay

__all__ = ["MomentArmDisplay", "StaticOptimizationDisplay", "TremorDisplay"]
