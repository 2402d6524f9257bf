"""EMG-driven wrist torque estimation with subject-specific calibration (spec section 2).

Neural input (:mod:`~carpus.emg.neural`) → filtering / normalisation / resampling
(:mod:`~carpus.emg.processing`; raw bipolar EMG → envelopes there too, read from C3D
files by :mod:`~carpus.emg.c3d`) → group-to-MTU mapping (:mod:`~carpus.emg.mapping`) →
CEINMS activation → Hill MTU → torque (:mod:`~carpus.emg.forward`), calibrated by
:class:`~carpus.emg.calibration.EMGDrivenModel`, judged by
:mod:`~carpus.emg.evaluation`; :mod:`~carpus.emg.synthetic` makes a participant with
known ground truth and :mod:`~carpus.emg.subject` reads a participant folder.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from carpus._deprecated import renamed
from carpus._lazy import lazy_exports

#: The public names are imported on first use (PEP 562), from the modules that the
#: ``if TYPE_CHECKING:`` imports below name.
_lazy_getattr, __dir__ = lazy_exports(__name__, globals())
#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"TrialEvaluation": "TrialEvaluationResult"},
                      fallback=_lazy_getattr)

# ``forward`` is also a submodule's name: importing carpus.emg.forward would rebind the
# attribute to the module, so the function is bound here, eagerly.
from carpus.emg.forward import forward

if TYPE_CHECKING:
    from carpus.emg.c3d import AnalogRecord, read_c3d_analogs, write_c3d_analogs
    from carpus.emg.calibration import (
        DEFAULT_FREE,
        FAST_ANNEALING,
        FITTED_ATTRIBUTES,
        AnnealingSettings,
        Bounds,
        EMGDrivenModel,
    )
    from carpus.emg.controls import excitation_controls
    from carpus.emg.evaluation import (
        TrialEvaluationResult,
        cycle_average,
        evaluate_trial,
        extract_cycles,
        participant_summary,
        pearson_r,
        rmse,
        time_normalise,
    )
    from carpus.emg.forward import (
        ForwardResult,
        SubjectParameters,
        Trial,
        default_parameters,
        forward,
        load_parameters,
        save_parameters,
    )
    from carpus.emg.mapping import MTU_NAMES, STRENGTH_GROUPS, TABLE_I, GroupMapping
    from carpus.emg.mtu_kinematics import (
        MONSABERT_SUBSTITUTES,
        MTUKinematics,
        kinematics_from_model,
        read_muscle_analysis,
        write_muscle_analysis,
    )
    from carpus.emg.neural import (
        MotorUnitDischarges,
        cumulative_spike_train,
        read_discharges,
        write_discharges,
    )
    from carpus.emg.processing import (
        BipolarSettings,
        FlatExcitationWarning,
        ProcessingSettings,
        SamplingRateWarning,
        bandpass,
        bipolar_envelope,
        envelope,
        lowpass,
        normalisation_factors,
        resample,
    )
    from carpus.emg.subject import Subject, load_subject
    from carpus.emg.synthetic import (
        SyntheticSettings,
        SyntheticSubject,
        bipolar_emg,
        ground_truth,
        synthetic_subject,
        write_bipolar_subject,
        write_subject,
    )

    __all__ = [
        "DEFAULT_FREE",
        "FAST_ANNEALING",
        "FITTED_ATTRIBUTES",
        "MONSABERT_SUBSTITUTES",
        "MTU_NAMES",
        "STRENGTH_GROUPS",
        "TABLE_I",
        "AnalogRecord",
        "AnnealingSettings",
        "BipolarSettings",
        "Bounds",
        "EMGDrivenModel",
        "FlatExcitationWarning",
        "ForwardResult",
        "GroupMapping",
        "MTUKinematics",
        "MotorUnitDischarges",
        "ProcessingSettings",
        "SamplingRateWarning",
        "Subject",
        "SubjectParameters",
        "SyntheticSettings",
        "SyntheticSubject",
        "Trial",
        "TrialEvaluationResult",
        "bandpass",
        "bipolar_emg",
        "bipolar_envelope",
        "cumulative_spike_train",
        "cycle_average",
        "default_parameters",
        "envelope",
        "evaluate_trial",
        "excitation_controls",
        "extract_cycles",
        "forward",
        "ground_truth",
        "kinematics_from_model",
        "load_parameters",
        "load_subject",
        "lowpass",
        "normalisation_factors",
        "participant_summary",
        "pearson_r",
        "read_c3d_analogs",
        "read_discharges",
        "read_muscle_analysis",
        "resample",
        "rmse",
        "save_parameters",
        "synthetic_subject",
        "time_normalise",
        "write_bipolar_subject",
        "write_c3d_analogs",
        "write_discharges",
        "write_muscle_analysis",
        "write_subject",
    ]
