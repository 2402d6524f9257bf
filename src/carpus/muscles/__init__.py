"""Hill-type muscle-tendon units: curves, rigid and elastic tendons, stiffness."""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._deprecated import renamed
from carpus._lazy import lazy_exports

#: The public names are imported on first use (PEP 562), from the modules that the
#: ``if TYPE_CHECKING:`` imports below name.
_lazy_getattr, __dir__ = lazy_exports(__name__, globals())


#: The old names of the solvers (``*Model``) and of their result (``MuscleTendonState``).
__getattr__ = renamed(__name__, {"AbstractMuscleModel": "AbstractMuscleSolver",
                                 "RigidTendonModel": "RigidTendonSolver",
                                 "EquilibriumTendonModel": "EquilibriumTendonSolver",
                                 "MuscleTendonState": "MuscleTendonResult"},
                      fallback=_lazy_getattr)

if TYPE_CHECKING:
    from carpus.muscles.curves import (
        CURVE_FAMILIES,
        AbstractCurve,
        ArctanForceVelocity,
        ConstantCurve,
        CurveSet,
        DeGrooteActiveForceLength,
        DeGrooteForceVelocity,
        DeGrootePassiveForceLength,
        DeGrooteTendonForceStrain,
        GaussianForceLength,
        MillardActiveForceLength,
        MillardForceVelocity,
        MillardForceVelocityInverse,
        MillardPassiveForceLength,
        MillardTendonForceStrain,
        NaturalSplineCurve,
        SimmSplineCurve,
        ThelenActiveForceLength,
        ThelenForceVelocity,
        ThelenPassiveForceLength,
        ThelenTendonForceStrain,
        ceinms_curves,
        curve_set,
        degroote2016_curves,
        millard2012_curves,
        thelen2003_curves,
        yao2012_curves,
    )
    from carpus.muscles.fiber_dynamics import (
        AbstractFiberVelocity,
        InverseForceVelocity,
        Millard2012FiberVelocity,
        RigidTendon,
        Schutte1993FiberVelocity,
        Thelen2003FiberVelocity,
    )
    from carpus.muscles.hill import (
        AbstractMuscleSolver,
        EquilibriumTendonSolver,
        MuscleTendonResult,
        RigidTendonSolver,
        equilibrium_elastic_tendon,
        fiber_length_derivative,
        pennation_angle,
        rigid_tendon,
    )
    from carpus.muscles.params import MuscleTendonParameters
    from carpus.muscles.stiffness import (
        MuscleStiffness,
        joint_stiffness,
        moment_arm_derivative,
        muscle_stiffness,
    )

    __all__ = [
        "CURVE_FAMILIES",
        "AbstractCurve",
        "ArctanForceVelocity",
        "ConstantCurve",
        "CurveSet",
        "DeGrooteActiveForceLength",
        "DeGrooteForceVelocity",
        "DeGrootePassiveForceLength",
        "DeGrooteTendonForceStrain",
        "GaussianForceLength",
        "MillardActiveForceLength",
        "MillardForceVelocity",
        "MillardForceVelocityInverse",
        "MillardPassiveForceLength",
        "MillardTendonForceStrain",
        "NaturalSplineCurve", "SimmSplineCurve",
        "ThelenActiveForceLength",
        "ThelenForceVelocity",
        "ThelenPassiveForceLength",
        "ThelenTendonForceStrain",
        "ceinms_curves",
        "curve_set",
        "degroote2016_curves",
        "millard2012_curves",
        "thelen2003_curves",
        "yao2012_curves",
        "MuscleTendonParameters",
        "MuscleTendonResult",
        "AbstractMuscleSolver",
        "RigidTendonSolver",
        "EquilibriumTendonSolver",
        "rigid_tendon",
        "equilibrium_elastic_tendon",
        "fiber_length_derivative",
        "pennation_angle",
        "AbstractFiberVelocity",
        "InverseForceVelocity",
        "Thelen2003FiberVelocity",
        "Millard2012FiberVelocity",
        "Schutte1993FiberVelocity",
        "RigidTendon",
        "MuscleStiffness",
        "muscle_stiffness",
        "joint_stiffness",
        "moment_arm_derivative",
    ]
