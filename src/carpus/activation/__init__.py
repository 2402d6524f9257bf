"""Activation dynamics: first-order and De Groote laws, CEINMS EMG-to-activation, FES.

* :mod:`carpus.activation.dynamics` — ``da/dt = f(a, u)`` laws and :func:`integrate_activation`.
* :mod:`carpus.activation.ceinms` — CEINMS recursive filter, delay and nonlinearities (spec 2.2).
* :mod:`carpus.activation.fes` — FES recruitment, force-frequency, calcium, fatigue and
  stimulation protocols (spec 1.5, 1.6).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._deprecated import renamed
from carpus._lazy import lazy_exports

#: The public names are imported on first use (PEP 562), from the modules that the
#: ``if TYPE_CHECKING:`` imports below name.
_lazy_getattr, __dir__ = lazy_exports(__name__, globals())
#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"ActivationTrajectory": "ActivationResult",
                                 "FESTrajectory": "FESResult"}, fallback=_lazy_getattr)

if TYPE_CHECKING:
    from carpus.activation.ceinms import (
        AbstractNonlinearity,
        CEINMSActivation,
        CEINMSResult,
        ExcitationClippedWarning,
        ExponentialNonlinearity,
        LinearNonlinearity,
        PiecewiseCoefficients,
        PiecewiseNonlinearity,
        recursive_filter,
    )
    from carpus.activation.dynamics import (
        AbstractActivation,
        ActivationResult,
        DeGrooteActivation,
        FirstOrderActivation,
        OpenSimFirstOrderActivation,
        Schutte1993Activation,
        activation_derivative,
        integrate_activation,
    )
    from carpus.activation.fes import (
        AbstractPulseWidthTrain,
        ConstantTrain,
        FatigueModel,
        FESActivation,
        FESResult,
        ForceFrequencyCurve,
        RecruitmentCurve,
        SampledTrain,
        SquareBurstTrain,
        Stimulation,
        StimulationProtocol,
    )
    from carpus.activation.parameters import ParameterRow, yao2012_parameters, yao2012_value

    __all__ = [
        "AbstractActivation",
        "FirstOrderActivation",
        "DeGrooteActivation",
        "OpenSimFirstOrderActivation",
        "Schutte1993Activation",
        "activation_derivative",
        "ActivationResult",
        "integrate_activation",
        "ExcitationClippedWarning",
        "AbstractNonlinearity",
        "LinearNonlinearity",
        "ExponentialNonlinearity",
        "PiecewiseNonlinearity",
        "PiecewiseCoefficients",
        "CEINMSActivation",
        "CEINMSResult",
        "recursive_filter",
        "RecruitmentCurve",
        "ForceFrequencyCurve",
        "FatigueModel",
        "FESActivation",
        "FESResult",
        "AbstractPulseWidthTrain",
        "ConstantTrain",
        "SquareBurstTrain",
        "SampledTrain",
        "Stimulation",
        "StimulationProtocol",
        "ParameterRow",
        "yao2012_parameters",
        "yao2012_value",
    ]
