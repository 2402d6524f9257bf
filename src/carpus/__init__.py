"""carpus: fast, tested musculoskeletal modelling of the human wrist.

>>> import carpus, numpy as np
>>> model = carpus.load_model("monsabert2018")
>>> q = np.deg2rad([[30.0, 0.0]])          # (n_poses, n_dof): flexion, deviation
>>> carpus.moment_arms(model, q).shape      # (n_poses, n_muscles, n_dof), metres
(1, 7, 2)
"""

from typing import TYPE_CHECKING

from carpus._lazy import lazy_exports
from carpus._readers import register_model_reader
from carpus._version import __version__

#: Module -> the public names it defines (``"*"``: the module itself). Nothing is imported
#: by ``import carpus``: each name, and each subpackage, is imported on first use (PEP 562),
#: so that numba, scipy and matplotlib load only when a kernel, a solver or a figure is
#: first used.
_EXPORTS: dict[str, tuple[str, ...]] = {
    "carpus.errors": ("CarpusError", "FileFormatError", "SpecError", "UnknownNameError"),
    "carpus.geometry": ("kinematics", "length", "lengthening_speed", "marker_positions",
                        "moment_arms", "path_geometry", "path_points", "segment_poses",
                        "wrap_states", "*"),
    "carpus.compiler": ("compile",),
    "carpus.model": ("Model",),
    "carpus.editing": ("edit",),
    "carpus.models": ("available_models", "load_model", "model_spec", "*"),
    "carpus.state": ("State", "default_state"),
    "carpus.dynamics": ("gravity_moments", "gravity_vector", "passive_moments", "*"),
    "carpus.dynamics.inverse": ("inverse_dynamics",),
    "carpus.dynamics.motion": ("Motion", "motion_from_table", "sine_motion"),
    "carpus.dynamics.forward": ("Simulation", "simulate"),
    "carpus.models.scaling": ("scale",),
    "carpus.optimization": ("JointReactionLimits", "StaticOptimizationProblem",
                            "static_optimization", "*"),
    "carpus.io": ("*",),
    "carpus.io.osim": ("read_osim",),
    "carpus.io.osim_write": ("write_osim",),
    **{f"carpus.{name}": ("*",) for name in ("activation", "cli", "emg", "muscles", "plot",
                                             "study")},
}

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

# The io layer's model-file readers, for ``load_model(path)`` in the models layer below it
# (a string: the reader and lxml are imported when a file is first read).
register_model_reader(".osim", "carpus.io.osim:read_osim")

if TYPE_CHECKING:  # the names as type checkers and editors see them
    from carpus import (
        activation,
        cli,
        dynamics,
        emg,
        geometry,
        io,
        models,
        muscles,
        optimization,
        plot,
        study,
    )
    from carpus.compiler import compile
    from carpus.dynamics import gravity_moments, gravity_vector, passive_moments
    from carpus.dynamics.forward import Simulation, simulate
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
    "__version__",
    "activation",
    "cli",
    "geometry",
    "models",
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
