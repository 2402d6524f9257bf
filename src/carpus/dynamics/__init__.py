"""Joint-level dynamics: passive moments (more to come with the tremor issue)."""

from carpus.dynamics.passive import (
    AbstractPassiveMoment,
    ExponentialBranch,
    MonsabertPassiveMoment,
    passive_moments,
)

__all__ = ["AbstractPassiveMoment", "ExponentialBranch", "MonsabertPassiveMoment", "passive_moments"]
