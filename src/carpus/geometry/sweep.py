"""Sweeps of one coordinate: lengths, excursions and moment arms along a range.

This is what the ``moment-arms`` CLI command, the demo and the plots compute.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from carpus._types import FloatArray
from carpus.errors import SpecError
from carpus.geometry.paths import path_geometry
from carpus.model import Model

__all__ = ["CoordinateSweep", "sweep_coordinate"]


@dataclass(frozen=True, slots=True, kw_only=True)
class CoordinateSweep:
    """Path geometry along a sweep of ``coordinate``.

    Attributes
    ----------
    coordinate : str
        Swept coordinate.
    q : (n, n_dof) rad
        The poses.
    length : (n, n_mus) m
    moment_arms : (n, n_mus, n_dof) m/rad
    excursion : (n, n_mus) m
        ``length`` minus the length at the pose nearest the swept coordinate's 0.
    """

    model_name: str
    muscle_names: tuple[str, ...]
    coordinate_names: tuple[str, ...]
    coordinate: str
    coordinate_rotational: tuple[bool, ...]
    q: FloatArray
    length: FloatArray
    moment_arms: FloatArray
    excursion: FloatArray

    @property
    def values(self) -> FloatArray:
        """Swept coordinate values (n,) rad."""
        return self.q[:, self.coordinate_names.index(self.coordinate)]

    def total_excursion(self) -> FloatArray:
        """Max minus min length per muscle over the sweep (n_mus,) m."""
        return self.length.max(axis=0) - self.length.min(axis=0)


def sweep_coordinate(
    model: Model,
    coordinate: str,
    values: FloatArray,
    fixed: Mapping[str, float] | None = None,
) -> CoordinateSweep:
    """Evaluate the paths while ``coordinate`` takes ``values`` (rad).

    Parameters
    ----------
    model : Model
    coordinate : str
        The swept coordinate.
    values : (n,) rad
    fixed : mapping of str to float, optional
        Values (rad) of other coordinates; the rest stay at their defaults.
    """
    j = model.coordinate(coordinate)
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or len(values) == 0:
        raise SpecError(f"sweep values must be a non-empty 1-D array; got shape {values.shape}")
    q = np.tile(model.coordinate_default, (len(values), 1))
    for name, v in (fixed or {}).items():
        if name == coordinate:
            raise SpecError(f"coordinate {name!r} is swept and cannot also be fixed")
        q[:, model.coordinate(name)] = v
    q[:, j] = values
    geom = path_geometry(model, q)
    ref = int(np.argmin(np.abs(values)))
    return CoordinateSweep(
        model_name=model.name,
        muscle_names=model.muscle_names,
        coordinate_names=model.coordinate_names,
        coordinate=coordinate,
        coordinate_rotational=tuple(bool(r) for r in model.coordinate_rotational),
        q=q,
        length=geom.length,
        moment_arms=geom.moment_arms,
        excursion=geom.length - geom.length[ref],
    )
