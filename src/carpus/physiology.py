"""The muscles' physiology as a compiled record: :class:`MusclePhysiology`.

One record per :class:`carpus.Model` (``model.physiology``) holds, muscle by muscle,
what makes a muscle's force and activation beyond its five scalar parameters: the
OpenSim class it was read as, its own curves, its fibre-velocity rule, its
activation dynamics, whether the tendon is rigid, and the fibre damping. Built-in
models leave the objects ``None`` (their curves follow the ``curve_family`` tag);
a model read from an ``.osim`` file carries the file's.

Layer rule: this module sits beside :mod:`carpus.model` and imports nothing from
:mod:`carpus.muscles` or :mod:`carpus.activation` at run time (types only when
type checking); :func:`carpus.compile` checks the objects' types.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from carpus._readonly import frozen
from carpus._types import FloatArray
from carpus.errors import SpecError

if TYPE_CHECKING:
    from carpus.activation.dynamics import AbstractActivation
    from carpus.muscles.curves import CurveSet

__all__ = ["MusclePhysiology"]


@dataclass(frozen=True, slots=True, kw_only=True)
class MusclePhysiology:
    """Per-muscle physiology of ``n_mus`` muscles (compiled, read-only).

    Attributes
    ----------
    names : (n_mus,) muscle names, as ``Model.muscle_names``.
    osim_class : (n_mus,) the OpenSim class each muscle was read as ("" if none),
        e.g. ``"Schutte1993Muscle_Deprecated"``.
    curves : (n_mus,) :class:`~carpus.muscles.curves.CurveSet` or None (None: the
        family of ``Model.curve_family``).
    fiber_velocity : (n_mus,) fibre-velocity rules
        (:mod:`carpus.muscles.fiber_dynamics`) or None.
    activation : (n_mus,) :class:`~carpus.activation.AbstractActivation` or None.
    rigid_tendon : (n_mus,) bool, True for an inextensible tendon.
    fiber_damping : (n_mus,) 1, normalised fibre damping d >= 0 (force
        ``F_max d v~`` along the fibre).
    """

    names: tuple[str, ...]
    osim_class: tuple[str, ...]
    curves: tuple[CurveSet | None, ...]
    fiber_velocity: tuple[Any, ...]
    activation: tuple[AbstractActivation | None, ...]
    rigid_tendon: NDArray[np.bool_]
    fiber_damping: FloatArray

    def __post_init__(self) -> None:
        names = tuple(self.names)
        n = len(names)
        object.__setattr__(self, "names", names)
        for fname in ("osim_class", "curves", "fiber_velocity", "activation"):
            value = tuple(getattr(self, fname))
            if len(value) != n:
                raise SpecError(
                    f"MusclePhysiology: {fname} must hold {n} entries (one per muscle); "
                    f"got {len(value)}")
            object.__setattr__(self, fname, value)
        for i, c in enumerate(self.osim_class):
            if not isinstance(c, str):
                raise SpecError(f"MusclePhysiology: osim_class of muscle {names[i]!r} must be "
                                f"a str; got {c!r}")
        rigid = np.asarray(self.rigid_tendon)
        if rigid.shape != (n,) or rigid.dtype != np.bool_:
            raise SpecError(f"MusclePhysiology: rigid_tendon must be a ({n},) bool array; "
                            f"got shape {rigid.shape}, dtype {rigid.dtype}")
        damp = np.asarray(self.fiber_damping, dtype=np.float64)
        if damp.shape != (n,):
            raise SpecError(f"MusclePhysiology: fiber_damping must have shape ({n},); "
                            f"got {damp.shape}")
        bad = ~(np.isfinite(damp) & (damp >= 0.0))
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise SpecError(f"MusclePhysiology: fiber_damping of muscle {names[i]!r} must be "
                            f"finite and >= 0; got {damp[i]!r}")
        object.__setattr__(self, "rigid_tendon", frozen(rigid, bool))
        object.__setattr__(self, "fiber_damping", frozen(damp))

    @property
    def n_muscles(self) -> int:
        """Number of muscles."""
        return len(self.names)

    @classmethod
    def default(cls, names: Sequence[str]) -> MusclePhysiology:
        """The record of muscles with nothing specified (built-in defaults)."""
        n = len(names)
        return cls(names=tuple(names), osim_class=("",) * n, curves=(None,) * n,
                   fiber_velocity=(None,) * n, activation=(None,) * n,
                   rigid_tendon=np.zeros(n, bool), fiber_damping=np.zeros(n))
