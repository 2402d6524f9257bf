"""HD-EMG front end: synthetic recordings, motor-unit decomposition, accuracy, files.

:mod:`~carpus.emg.hdemg.generator` makes HD-EMG with ground truth (Fuglevand pools
driven by an excitation profile, propagating Hermite–Rodriguez MUAPs over 13×5
grids, noise at an SNR); :mod:`~carpus.emg.hdemg.decompose` separates each grid
into motor-unit discharges (extension, whitening, fixed-point iterations,
two-class clustering of s|s| peaks, CKC refinement, duplicate removal; mains
notch and bad-channel flags);
:mod:`~carpus.emg.hdemg.quality` (SIL, PNR, rate, CoV) and
:mod:`~carpus.emg.hdemg.accuracy` (RoA with lag search, sensitivity, precision,
matching) judge the result; :mod:`~carpus.emg.hdemg.oracle` says which true units
are detectable; :mod:`~carpus.emg.hdemg.formats` reads ``.otb+`` and generic
arrays, :mod:`~carpus.emg.hdemg.otb_mat` OTBioLab+ ``.mat`` exports (with OTB's
reference decomposition and the force), :mod:`~carpus.emg.hdemg.openhdemg_json`
openhdemg's JSON emgfile, :mod:`~carpus.emg.hdemg.demuse` DEMUSE/MUedit
decompositions. Discharges are :class:`carpus.emg.MotorUnitDischarges`, one group per grid,
so cumulative spike trains feed the EMG-driven pipeline directly.
"""

from carpus.emg.hdemg.accuracy import Agreement, Matching, match_units, rate_of_agreement
from carpus.emg.hdemg.decompose import (
    Acceptance,
    BadChannelWarning,
    Contrast,
    Deflation,
    Restart,
    SilMethod,
    DecompositionResult,
    DecompositionSettings,
    MotorUnit,
    NoMotorUnitsWarning,
    SaturatedChannelWarning,
    decompose,
)
from carpus.emg.hdemg.demuse import read_decomposition_mat
from carpus.emg.hdemg.formats import read_hdemg, read_otb_plus, write_hdemg
from carpus.emg.hdemg.generator import GeneratorSettings, SyntheticHDEMG, default_excitation, generate
from carpus.emg.hdemg.layout import LAYOUTS, GridLayout, HDEMGRecording, as_recording, grid_layout
from carpus.emg.hdemg.openhdemg_json import OpenHDEMGFile, read_openhdemg, write_openhdemg
from carpus.emg.hdemg.otb_mat import OTBExport, read_otb_mat
from carpus.emg.hdemg.oracle import OracleUnit, detectable_units
from carpus.emg.hdemg.quality import (
    discharge_rate,
    isi_cov,
    pulse_to_noise,
    silhouette,
    silhouette_squared,
)

__all__ = [
    "Agreement", "Matching", "match_units", "rate_of_agreement",
    "Acceptance", "BadChannelWarning", "Deflation", "Restart", "SilMethod",
    "Contrast", "DecompositionResult", "DecompositionSettings", "MotorUnit", "NoMotorUnitsWarning",
    "SaturatedChannelWarning", "decompose",
    "read_hdemg", "read_otb_plus", "write_hdemg", "OTBExport", "read_otb_mat",
    "OpenHDEMGFile", "read_openhdemg", "write_openhdemg", "read_decomposition_mat",
    "GeneratorSettings", "SyntheticHDEMG", "default_excitation", "generate",
    "LAYOUTS", "GridLayout", "HDEMGRecording", "as_recording", "grid_layout",
    "OracleUnit", "detectable_units",
    "discharge_rate", "isi_cov", "pulse_to_noise", "silhouette", "silhouette_squared",
]


def __getattr__(name: str) -> object:
    if name == "Decomposition":  # deprecated alias (issue 14: results are named *Result)
        import importlib  # (the package's name ``decompose`` is the function)

        return getattr(importlib.import_module("carpus.emg.hdemg.decompose"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
