"""Muscle-tendon unit parameters: :class:`MuscleTendonParameters`.

A frozen struct of per-muscle arrays (SI units, radians) plus one
:class:`~carpus.muscles.curves.CurveSet` per muscle, built from a compiled
:class:`carpus.Model` with :meth:`MuscleTendonParameters.from_model` or directly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from carpus._readonly import frozen
from carpus._types import FloatArray
from carpus.errors import SpecError
from carpus.model import Model
from carpus.muscles import _kernels as K
from carpus.muscles.curves import CURVE_FAMILIES, CurveSet, curve_set

__all__ = ["MuscleTendonParameters"]


_ARRAYS = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
           "pennation_angle", "max_contraction_velocity", "strength", "gamma", "damping")


@dataclass(frozen=True, slots=True, kw_only=True)
class MuscleTendonParameters:
    """Hill-type muscle-tendon parameters of ``n_mus`` muscles (spec 2.3, 2.4).

    Attributes
    ----------
    max_isometric_force : (n_mus,) N, F_max > 0.
    optimal_fiber_length : (n_mus,) m, l_opt > 0.
    tendon_slack_length : (n_mus,) m, l_ts > 0.
    pennation_angle : (n_mus,) rad, φ0 at l_opt, in [0, π/2).
    max_contraction_velocity : (n_mus,) l_opt/s, v_max > 0; default 10 (CEINMS
        ``MTU.h`` and OpenSim default).
    strength : (n_mus,) 1, CEINMS strength coefficient s > 0 (multiplies F_max);
        default 1.
    gamma : (n_mus,) 1, CEINMS activation-dependent optimal length
        ``l_opt(a) = l_opt (γ (1 - a) + 1)``, in [0, 1). Default 0 (no shift,
        as OpenSim and Yao); CEINMS's own default is γ = 0.15 (``mtuDefault``).
    damping : (n_mus,) 1, fibre damping d_m ≥ 0, force ``s F_max d_m v~`` along
        the fibre. Default 0; CEINMS's ``mtuDefault`` uses 0.1 and Millard 2012
        uses 0.1 to keep the inverted force-velocity relation well posed.
    curves : tuple of n_mus :class:`CurveSet`.
    names : tuple of n_mus muscle names.

    Every default above is a choice of carpus where the papers give none or
    disagree; all are overridable (``dataclasses.replace`` or the constructor).
    """

    max_isometric_force: FloatArray
    optimal_fiber_length: FloatArray
    tendon_slack_length: FloatArray
    pennation_angle: FloatArray
    curves: tuple[CurveSet, ...]
    max_contraction_velocity: FloatArray | float = 10.0
    strength: FloatArray | float = 1.0
    gamma: FloatArray | float = 0.0
    damping: FloatArray | float = 0.0
    names: tuple[str, ...] = ()
    _packed: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = np.size(self.max_isometric_force)
        for name in _ARRAYS:
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.ndim == 0:
                a = np.full(n, float(a))
            if a.shape != (n,):
                raise SpecError(
                    f"MuscleTendonParameters: {name} must have shape ({n},); got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise SpecError(f"MuscleTendonParameters: {name} must be finite; got {a}")
            object.__setattr__(self, name, frozen(a))
        checks = (
            ("max_isometric_force", self.max_isometric_force > 0, "> 0"),
            ("optimal_fiber_length", self.optimal_fiber_length > 0, "> 0"),
            ("tendon_slack_length", self.tendon_slack_length > 0, "> 0"),
            ("pennation_angle", (self.pennation_angle >= 0) & (self.pennation_angle < np.pi / 2),
             "in [0, pi/2)"),
            ("max_contraction_velocity", self.max_contraction_velocity > 0, "> 0"),
            ("strength", self.strength > 0, "> 0"),
            ("gamma", (self.gamma >= 0) & (self.gamma < 1), "in [0, 1)"),
            ("damping", self.damping >= 0, ">= 0"),
        )
        for name, ok, rule in checks:
            if not np.all(ok):
                bad = getattr(self, name)[~ok][0]
                raise SpecError(f"MuscleTendonParameters: {name} must be {rule}; got {bad}")
        curves = tuple(self.curves)
        if len(curves) != n or not all(isinstance(c, CurveSet) for c in curves):
            raise SpecError(
                f"MuscleTendonParameters: curves must hold {n} CurveSet; got {len(curves)}")
        object.__setattr__(self, "curves", curves)
        names = tuple(self.names) or tuple(f"muscle{i}" for i in range(n))
        if len(names) != n:
            raise SpecError(f"MuscleTendonParameters: names must hold {n} names; got {len(names)}")
        object.__setattr__(self, "names", names)
        kinds, cp = K.pack([c.kernels for c in curves])
        mp = np.zeros((n, K.N_PARAM))
        mp[:, K.F_MAX] = self.max_isometric_force
        mp[:, K.L_OPT] = self.optimal_fiber_length
        mp[:, K.L_TS] = self.tendon_slack_length
        mp[:, K.HEIGHT] = self.optimal_fiber_length * np.sin(self.pennation_angle)
        mp[:, K.V_MAX] = self.max_contraction_velocity
        mp[:, K.STRENGTH] = self.strength
        mp[:, K.GAMMA] = self.gamma
        mp[:, K.DAMPING] = self.damping
        for a in (kinds, cp, mp):
            a.setflags(write=False)
        object.__setattr__(self, "_packed", (kinds, cp, mp))

    @property
    def n_muscles(self) -> int:
        """Number of muscles."""
        return int(self.max_isometric_force.size)

    @property
    def fiber_height(self) -> FloatArray:
        """(n_mus,) m, constant fibre thickness ``h = l_opt sin φ0`` of the pennation rule."""
        return self.optimal_fiber_length * np.sin(self.pennation_angle)

    @classmethod
    def from_model(
        cls,
        model: Model,
        *,
        curves: CurveSet | str | Sequence[CurveSet] | None = None,
        strength: float | FloatArray = 1.0,
        gamma: float | FloatArray = 0.0,
        damping: float | FloatArray | None = None,
    ) -> MuscleTendonParameters:
        """Parameters of the muscles of a compiled model.

        Parameters
        ----------
        model : the compiled model (F_max, l_opt, l_ts, φ0, v_max are taken from it).
        curves : one CurveSet or family tag for every muscle, or one CurveSet per
            muscle. By default each muscle's own curves (``model.physiology.curves``,
            e.g. the curves of an ``.osim`` file), and where it has none its
            ``model.curve_family`` tag, which must then be one of
            :data:`~carpus.muscles.curves.CURVE_FAMILIES`.
        strength, gamma : scalars or (n_mus,) arrays (see the class).
        damping : scalar or (n_mus,) array; by default the model's own fibre damping
            (``model.physiology.fiber_damping``, 0 for the built-in models).

        Departures
        ----------
        The damping multiplies ``v~ = v_m / (v_max l_opt)``. Schutte 1993's
        ``damping`` multiplies ``v_m time_scale / l_opt``: the two agree when
        ``v_max time_scale = 1`` (``wrist.osim``: 10 l_opt/s and 0.1 s); at zero
        fibre velocity (static equilibrium) damping has no effect at all.
        """
        n = model.n_muscles
        own = model.physiology.curves
        if curves is None:
            tags = [t for t, c in zip(model.curve_family, own, strict=True) if c is None]
            bad = sorted({t for t in tags if t not in CURVE_FAMILIES})
            if bad:
                raise SpecError(
                    f"MuscleTendonParameters.from_model: model {model.name!r} has curve family "
                    f"tag(s) {', '.join(bad)} that name no curve set; pass curves= one of "
                    f"{', '.join(sorted(CURVE_FAMILIES))} or CurveSet objects")
            cache = {t: curve_set(t) for t in set(tags)}
            sets = tuple(c if c is not None else cache[t]
                         for t, c in zip(model.curve_family, own, strict=True))
        elif isinstance(curves, str):
            sets = (curve_set(curves),) * n
        elif isinstance(curves, CurveSet):
            sets = (curves,) * n
        else:
            sets = tuple(curves)
        return cls(
            max_isometric_force=model.max_isometric_force,
            optimal_fiber_length=model.optimal_fiber_length,
            tendon_slack_length=model.tendon_slack_length,
            pennation_angle=model.pennation_angle,
            max_contraction_velocity=model.max_contraction_velocity,
            strength=strength,
            gamma=gamma,
            damping=model.physiology.fiber_damping if damping is None else damping,
            curves=sets,
            names=model.muscle_names,
        )
