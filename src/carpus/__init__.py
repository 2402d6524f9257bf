"""carpus: fast, tested musculoskeletal modelling of the human wrist.

>>> import carpus, numpy as np
>>> model = carpus.load_model("monsabert2018")
>>> q = np.deg2rad([[30.0, 0.0]])          # (n_poses, n_dof): flexion, deviation
>>> carpus.moment_arms(model, q).shape      # (n_poses, n_muscles, n_dof), metres
(1, 7, 2)
"""

from carpus.errors import CarpusError, FileFormatError, SpecError, UnknownNameError
from carpus.geometry import (
    kinematics,
    length,
    lengthening_speed,
    marker_positions,
    moment_arms,
    path_geometry,
    path_points,
    segment_poses,
    wrap_states,
)
from carpus.compiler import compile  # noqa: I001  (after the geometry layer it compiles)
from carpus.model import Model
from carpus.editing import edit
from carpus.models import available_models, load_model, model_spec
from carpus.state import State, default_state

from carpus import activation, dynamics, io, muscles, optimization  # noqa: E402  (subpackages)
from carpus.dynamics import gravity_moments, gravity_vector, passive_moments  # noqa: E402
from carpus.dynamics.inverse import inverse_dynamics  # noqa: E402
from carpus.dynamics.motion import Motion, motion_from_table, sine_motion  # noqa: E402
from carpus.dynamics.forward import Simulation, simulate  # noqa: E402
from carpus.models.scaling import scale  # noqa: E402
from carpus.optimization import (  # noqa: E402
    JointReactionLimits,
    StaticOptimizationProblem,
    static_optimization,
)

__version__ = "0.1.0"

#: Subpackages imported on first use (``carpus.emg``, ``carpus.study``, ...): their
#: dependencies (dask, pyarrow, matplotlib) are not loaded by ``import carpus``.
_LAZY_SUBPACKAGES = ("emg", "study", "plot", "models", "geometry", "cli")


#: Functions imported on first use, with the module that holds them: the ``.osim``
#: reader and writer need lxml, which ``import carpus`` does not load.
_LAZY_FUNCTIONS = {"read_osim": "carpus.io.osim", "write_osim": "carpus.io.osim_write"}


def __getattr__(name: str) -> object:
    import importlib

    if name in _LAZY_SUBPACKAGES:
        return importlib.import_module(f"carpus.{name}")
    if name in _LAZY_FUNCTIONS:
        return getattr(importlib.import_module(_LAZY_FUNCTIONS[name]), name)
    raise AttributeError(f"module 'carpus' has no attribute {name!r}")

__all__ = [
    "CarpusError",
    "FileFormatError",
    "SpecError",
    "UnknownNameError",
    "Model",
    "compile",
    "edit",
    "State",
    "default_state",
    "available_models",
    "load_model",
    "model_spec",
    "kinematics",
    "segment_poses",
    "marker_positions",
    "length",
    "lengthening_speed",
    "moment_arms",
    "path_geometry",
    "path_points",
    "wrap_states",
    "activation",
    "dynamics",
    "io",
    "muscles",
    "optimization",
    "emg",
    "study",
    "plot",
    "gravity_moments",
    "gravity_vector",
    "passive_moments",
    "inverse_dynamics",
    "Motion",
    "motion_from_table",
    "sine_motion",
    "read_osim",
    "write_osim",
    "scale",
    "simulate",
    "Simulation",
    "JointReactionLimits",
    "StaticOptimizationProblem",
    "static_optimization",
]
