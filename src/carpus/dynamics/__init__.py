"""Joint-level dynamics: passive moments and gravity."""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._lazy import lazy_exports

#: Module -> the public names it defines, imported on first use (PEP 562).
_EXPORTS: dict[str, tuple[str, ...]] = {
    "carpus.dynamics.gravity": ("POSTURES", "gravity_moments", "gravity_potential",
                                "gravity_vector"),
    "carpus.dynamics.passive": ("YAO2012_EDRICH_CONSTANTS", "AbstractPassiveMoment",
                                "EdrichPassiveMoment", "ExponentialBranch",
                                "MonsabertPassiveMoment", "passive_moments"),
}

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

if TYPE_CHECKING:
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
