"""carpus: fast, tested musculoskeletal modelling of the human wrist.

>>> import carpus, numpy as np
>>> model = carpus.load_model("monsabert2018")
>>> q = np.deg2rad([[30.0, 0.0]])          # (n_poses, n_dof): flexion, deviation
>>> carpus.moment_arms(model, q).shape      # (n_poses, n_muscles, n_dof), metres
(1, 7, 2)
"""

from typing import TYPE_CHECKING

from carpus._deprecated import renamed
from carpus._lazy import lazy_exports
from carpus._readers import register_model_reader
from carpus._version import __version__

#: The public names are imported on first use (PEP 562), from the modules that the
#: ``if TYPE_CHECKING:`` imports below name.
_lazy_getattr, __dir__ = lazy_exports(__name__, globals())
#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"Simulation": "SimulationResult"}, fallback=_lazy_getattr)

# The io layer's model-file readers, for ``load_model(path)`` in the models layer below it
# (a string: the reader and lxml are imported when a file is first read).
register_model_reader(".osim", "carpus.io.osim:read_osim")

if TYPE_CHECKING:  # the public names: read by type checkers, and by lazy_exports at run time
    from carpus import activation, dynamics, emg, io, muscles, optimization, plot, study
    # attributes too, not in __all__ (the API reference gives them pages of their own)
    from carpus import cli, geometry, models  # noqa: F401
    from carpus.compiler import compile
    from carpus.dynamics import gravity_moments, gravity_vector, passive_moments
    from carpus.dynamics.forward import SimulationResult, simulate
    from carpus.dynamics.inverse import inverse_dynamics
    from carpus.dynamics.motion import Motion, motion_from_table, sine_motion
    from carpus.editing import edit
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
    from carpus.io.osim import read_osim
    from carpus.io.osim_write import write_osim
    from carpus.model import Model
    from carpus.models import available_models, load_model, model_spec
    from carpus.models.scaling import scale
    from carpus.optimization import (
        JointReactionLimits,
        StaticOptimizationProblem,
        static_optimization,
    )
    from carpus.state import State, default_state

    __all__ = [
        "CarpusError",
        "FileFormatError",
        "JointReactionLimits",
        "Model",
        "Motion",
        "SimulationResult",
        "SpecError",
        "State",
        "StaticOptimizationProblem",
        "UnknownNameError",
        "__version__",
        "activation",
        "available_models",
        "compile",
        "default_state",
        "dynamics",
        "edit",
        "emg",
        "gravity_moments",
        "gravity_vector",
        "inverse_dynamics",
        "io",
        "kinematics",
        "length",
        "lengthening_speed",
        "load_model",
        "marker_positions",
        "model_spec",
        "moment_arms",
        "motion_from_table",
        "muscles",
        "optimization",
        "passive_moments",
        "path_geometry",
        "path_points",
        "plot",
        "read_osim",
        "scale",
        "segment_poses",
        "simulate",
        "sine_motion",
        "static_optimization",
        "study",
        "wrap_states",
        "write_osim",
    ]
