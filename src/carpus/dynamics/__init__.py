"""Joint-level dynamics: passive moments and gravity."""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._lazy import lazy_exports

#: The public names are imported on first use (PEP 562), from the modules that the
#: ``if TYPE_CHECKING:`` imports below name.
__getattr__, __dir__ = lazy_exports(__name__, globals())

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
