"""Kinematics, wrapping and muscle paths."""

from carpus.geometry.kinematics import Kinematics, kinematics, marker_positions, segment_poses
from carpus.geometry.paths import (
    AbstractPathSet,
    PathGeometry,
    PointPathSet,
    PolynomialPathSet,
    length,
    lengthening_speed,
    moment_arms,
    path_geometry,
    path_points,
    wrap_states,
)
from carpus.geometry.wrapping import WrapResult, wrap_cylinder

__all__ = [
    "Kinematics",
    "kinematics",
    "marker_positions",
    "segment_poses",
    "AbstractPathSet",
    "PathGeometry",
    "PointPathSet",
    "PolynomialPathSet",
    "length",
    "lengthening_speed",
    "moment_arms",
    "path_geometry",
    "path_points",
    "wrap_states",
    "WrapResult",
    "wrap_cylinder",
]
