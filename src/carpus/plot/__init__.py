"""Display objects: compute once, then ``.plot(ax=None)`` (scikit-learn style)."""

from carpus.plot.moment_arms import MomentArmDisplay

__all__ = ["MomentArmDisplay"]
