"""HD-EMG front end: synthetic recordings, motor-unit decomposition, accuracy, files.

:mod:`~carpus.emg.hdemg.generator` makes HD-EMG with ground truth (Fuglevand pools
driven by an excitation profile, propagating Hermite–Rodriguez MUAPs over 13×5
grids, noise at an SNR); :mod:`~carpus.emg.hdemg.decompose` separates each grid
into motor-unit discharges (extension, whitening, fixed-point iterations,
|s| two-class clustering, CKC refinement, duplicate removal);
:mod:`~carpus.emg.hdemg.quality` (SIL, PNR, rate, CoV) and
:mod:`~carpus.emg.hdemg.accuracy` (RoA with lag search, sensitivity, precision,
matching) judge the result; :mod:`~carpus.emg.hdemg.oracle` says which true units
are detectable; :mod:`~carpus.emg.hdemg.formats` reads ``.otb+`` and generic
arrays, :mod:`~carpus.emg.hdemg.otb_mat` OTBioLab+ ``.mat`` exports (with OTB's
reference decomposition and the force). Discharges are :class:`carpus.emg.MotorUnitDischarges`, one group per grid,
so cumulative spike trains feed the EMG-driven pipeline directly.
"""

from carpus.emg.hdemg.accuracy import Agreement, Matching, match_units, rate_of_agreement
from carpus.emg.hdemg.decompose import (
    Contrast,
    Decomposition,
    DecompositionSettings,
    MotorUnit,
    NoMotorUnitsWarning,
    SaturatedChannelWarning,
    decompose,
)
from carpus.emg.hdemg.formats import read_hdemg, read_otb_plus, write_hdemg
from carpus.emg.hdemg.generator import GeneratorSettings, SyntheticHDEMG, default_excitation, generate
from carpus.emg.hdemg.layout import LAYOUTS, GridLayout, HDEMGRecording, as_recording, grid_layout
from carpus.emg.hdemg.otb_mat import OTBExport, read_otb_mat
from carpus.emg.hdemg.oracle import OracleUnit, detectable_units
from carpus.emg.hdemg.quality import discharge_rate, isi_cov, pulse_to_noise, silhouette

__all__ = [
    "Agreement", "Matching", "match_units", "rate_of_agreement",
    "Contrast", "Decomposition", "DecompositionSettings", "MotorUnit", "NoMotorUnitsWarning",
    "SaturatedChannelWarning", "decompose",
    "read_hdemg", "read_otb_plus", "write_hdemg", "OTBExport", "read_otb_mat",
    "GeneratorSettings", "SyntheticHDEMG", "default_excitation", "generate",
    "LAYOUTS", "GridLayout", "HDEMGRecording", "as_recording", "grid_layout",
    "OracleUnit", "detectable_units",
    "discharge_rate", "isi_cov", "pulse_to_noise", "silhouette",
]
