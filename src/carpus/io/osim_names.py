"""OpenSim element tables shared by the ``.osim`` reader and the OpenSim 3 upgrade."""

from __future__ import annotations

__all__ = ["SIMPLE_JOINTS", "DEFAULT_MIN_CONTROL"]

#: Joint types with fixed axes: (kind, axis in the parent frame F) in OpenSim's order of
#: coordinates, as the transform axes of the equivalent ``CustomJoint`` (the reader
#: applies the translations, along F's axes, before the rotations: X = [R1 R2 R3, t]).
SIMPLE_JOINTS: dict[str, list[tuple[str, tuple[float, float, float]]]] = {
    "PinJoint": [("rotation", (0.0, 0.0, 1.0))],
    "SliderJoint": [("translation", (1.0, 0.0, 0.0))],
    "UniversalJoint": [("rotation", (1.0, 0.0, 0.0)), ("rotation", (0.0, 1.0, 0.0))],
    "GimbalJoint": [("rotation", (1.0, 0.0, 0.0)), ("rotation", (0.0, 1.0, 0.0)),
                    ("rotation", (0.0, 0.0, 1.0))],
    "WeldJoint": [],
    # SimTK's Ball mobilizer with Euler angles (OpenSim's default): body-fixed X-Y-Z
    "BallJoint": [("rotation", (1.0, 0.0, 0.0)), ("rotation", (0.0, 1.0, 0.0)),
                  ("rotation", (0.0, 0.0, 1.0))],
    # Planar: rotation about z, then x and y translations along F's axes
    "PlanarJoint": [("rotation", (0.0, 0.0, 1.0)), ("translation", (1.0, 0.0, 0.0)),
                    ("translation", (0.0, 1.0, 0.0))],
    # Free: body-fixed X-Y-Z rotations, then x, y and z translations along F's axes
    "FreeJoint": [("rotation", (1.0, 0.0, 0.0)), ("rotation", (0.0, 1.0, 0.0)),
                  ("rotation", (0.0, 0.0, 1.0)), ("translation", (1.0, 0.0, 0.0)),
                  ("translation", (0.0, 1.0, 0.0)), ("translation", (0.0, 0.0, 1.0))],
}

#: OpenSim 4's own default ``min_control`` of the muscle types carpus reads, used when a
#: file has none. Before Version 30513 OpenSim wrote ``min_control`` 0 whatever the
#: muscle's minimum activation; OpenSim 4 drops such a 0 so that the default applies.
DEFAULT_MIN_CONTROL: dict[str, float] = {
    "Thelen2003Muscle": 0.01, "Millard2012EquilibriumMuscle": 0.01,
    "Millard2012AccelerationMuscle": 0.0, "RigidTendonMuscle": 0.0,
    "Schutte1993Muscle_Deprecated": 0.0, "DeGrooteFregly2016Muscle": 0.0,
}
