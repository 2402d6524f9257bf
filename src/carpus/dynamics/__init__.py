"""Joint-level dynamics: passive moments and gravity."""

from carpus.dynamics.gravity import POSTURES, gravity_moments, gravity_potential, gravity_vector
from carpus.dynamics.passive import (
    YAO2012_EDRICH_CONSTANTS,
    AbstractPassiveMoment,
    EdrichPassiveMoment,
    ExponentialBranch,
    MonsabertPassiveMoment,
    passive_moments,
)

__all__ = [
    "AbstractPassiveMoment",
    "ExponentialBranch",
    "MonsabertPassiveMoment",
    "EdrichPassiveMoment",
    "YAO2012_EDRICH_CONSTANTS",
    "passive_moments",
    "POSTURES",
    "gravity_vector",
    "gravity_moments",
    "gravity_potential",
]
