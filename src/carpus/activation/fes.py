"""Functional electrical stimulation (FES): recruitment, force-frequency, calcium, fatigue.

The Zhang 2011 / Riener 1996 family used by Yao et al. 2012 (spec 1.5, 1.6)::

    u  = a_r(PW) a_f(f)                                       excitation
    da/dt = (u^2 - u a)/tau_act + (u - a)/tau_deact           calcium dynamics
    dp/dt = (p_min - p) a lam(f)/T_fat + (1 - p)(1 - a lam(f))/T_rec    fitness

Pulse widths are in seconds and frequencies in Hz inside (100 us = 1e-4 s).
"""

from __future__ import annotations

import abc
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numba
import numpy as np
from numpy.typing import NDArray

from carpus._deprecated import renamed
from carpus._types import FloatArray
from carpus.activation import _validate as v
from carpus.activation.dynamics import FirstOrderActivation, _time_grid
from carpus.errors import CarpusError, SpecError, unknown
from carpus.status import StatusMixin, describe, finite_status

__all__ = [
    "train_edges",
    "RecruitmentCurve",
    "ForceFrequencyCurve",
    "FatigueModel",
    "FESActivation",
    "FESResult",
    "AbstractPulseWidthTrain",
    "ConstantTrain",
    "SquareBurstTrain",
    "SampledTrain",
    "Stimulation",
    "StimulationProtocol",
]


@dataclass(frozen=True, slots=True, kw_only=True)
class RecruitmentCurve:
    """Recruitment by pulse width: 0 below ``pw_threshold``, linear, 1 above ``pw_saturation``.

    ``a_r(PW) = clip((PW - PW_d) / (PW_s - PW_d), 0, 1)`` (spec 1.5).

    Attributes
    ----------
    pw_threshold : float
        ``PW_d`` (s), >= 0. Yao 2012 Table 3: 100 us [PAPER].
    pw_saturation : float
        ``PW_s`` (s), > ``PW_d``. Yao 2012 Table 3: 500 us [PAPER].
    """

    pw_threshold: float = 100e-6
    pw_saturation: float = 500e-6

    def __post_init__(self) -> None:
        v.nonnegative(self, "pw_threshold")
        v.finite(self, "pw_saturation")
        if self.pw_saturation <= self.pw_threshold:
            raise SpecError(
                f"{type(self).__name__}.pw_saturation must be > pw_threshold "
                f"({self.pw_threshold!r} s); got {self.pw_saturation!r}"
            )

    def __call__(self, pulse_width: FloatArray) -> FloatArray:
        """Recruited fraction (unit-free) for pulse widths (s), any shape."""
        pw = np.asarray(pulse_width, dtype=np.float64)
        span = self.pw_saturation - self.pw_threshold
        return np.clip((pw - self.pw_threshold) / span, 0.0, 1.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class ForceFrequencyCurve:
    """Force-frequency response ``a_f(f) = (q f)^2 / (1 + (q f)^2)`` (spec 1.5).

    Attributes
    ----------
    q : float
        s, > 0. [DEFAULT 0.1 s: the DSc code hard-codes ``0.1 f``; a_f(20 Hz) = 0.8.]
    """

    q: float = 0.1

    def __post_init__(self) -> None:
        v.positive(self, "q")

    def __call__(self, frequency: FloatArray) -> FloatArray:
        """Unit-free response for pulse frequencies (Hz, >= 0), any shape."""
        x = (self.q * np.asarray(frequency, dtype=np.float64)) ** 2
        return x / (1.0 + x)


@dataclass(frozen=True, slots=True, kw_only=True)
class FatigueModel:
    """Riener-type muscle fitness ``p`` (spec 1.5).

    ``dp/dt = (p_min - p) a lam(f) / T_fat + (1 - p)(1 - a lam(f)) / T_rec`` with
    ``lam(f) = 1 - beta + beta (f / f_ref)^2``.

    Attributes
    ----------
    beta : float
        Shaping factor in [0, 1]; 0.6 (Yao Table 3, label inferred; DSc code).
    p_min : float
        Minimum fitness in [0, 1). [DEFAULT 0.2, DSc code.]
    t_fat : float
        Fatigue time constant (s), > 0. [DEFAULT 18 s, DSc code.]
    t_rec : float
        Recovery time constant (s), > 0. [DEFAULT 30 s, DSc code early version; later 40.]
    f_ref : float
        Reference frequency (Hz), > 0. [DEFAULT 100 Hz, DSc code.]

    Departures from the published model
    -----------------------------------
    For ``f > f_ref`` the product ``a lam(f)`` can exceed 1, which makes the
    recovery term negative and drives ``p`` below ``p_min``. The product is capped
    at 1 here, so ``p`` stays in ``[p_min, 1]`` for every input; below ``f_ref``
    (Yao: 20 Hz) nothing changes.
    """

    beta: float = 0.6
    p_min: float = 0.2
    t_fat: float = 18.0
    t_rec: float = 30.0
    f_ref: float = 100.0

    def __post_init__(self) -> None:
        v.in_closed(self, "beta", 0.0, 1.0)
        v.finite(self, "p_min")
        if not 0.0 <= self.p_min < 1.0:
            raise SpecError(f"{type(self).__name__}.p_min must be in [0, 1); got {self.p_min!r}")
        v.positive(self, "t_fat", "t_rec", "f_ref")

    def frequency_factor(self, frequency: FloatArray) -> FloatArray:
        """``lam(f)`` (unit-free) for pulse frequencies ``f`` (Hz), any shape."""
        f = np.asarray(frequency, dtype=np.float64)
        return 1.0 - self.beta + self.beta * (f / self.f_ref) ** 2

    def load(self, activation: FloatArray, frequency: FloatArray) -> FloatArray:
        """The fatiguing load ``min(a lam(f), 1)`` in [0, 1]."""
        a = np.asarray(activation, dtype=np.float64)
        return np.clip(a * self.frequency_factor(frequency), 0.0, 1.0)

    def derivative(
        self, p: FloatArray, activation: FloatArray, frequency: FloatArray
    ) -> FloatArray:
        """``dp/dt`` (1/s), broadcasting over all arguments."""
        x = self.load(activation, frequency)
        p = np.asarray(p, dtype=np.float64)
        return (self.p_min - p) * x / self.t_fat + (1.0 - p) * (1.0 - x) / self.t_rec


# --------------------------------------------------------------------------- stimulation


class AbstractPulseWidthTrain(abc.ABC):
    """A pulse-width command ``PW(t)`` (s) for one muscle, evaluated at any times ``t`` (s)."""

    __slots__ = ()

    @abc.abstractmethod
    def __call__(self, t: FloatArray) -> FloatArray:
        """Pulse widths (s), same shape as ``t``."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ConstantTrain(AbstractPulseWidthTrain):
    """A constant pulse width (s), >= 0; 0 means unstimulated."""

    pulse_width: float = 0.0

    def __post_init__(self) -> None:
        v.nonnegative(self, "pulse_width")

    def __call__(self, t: FloatArray) -> FloatArray:
        return np.full(np.shape(t), float(self.pulse_width))


@dataclass(frozen=True, slots=True, kw_only=True)
class SquareBurstTrain(AbstractPulseWidthTrain):
    """Square bursts of pulse width at a (tremor) frequency.

    ``PW(t) = pulse_width`` if ``frac(f_b t - phase / 2 pi) < duty_cycle`` else
    ``baseline``: the burst starts at ``t = phase / (2 pi f_b)`` (mod the period).

    Attributes
    ----------
    pulse_width : float
        s, >= 0, during a burst.
    burst_frequency : float
        Hz, > 0 (Yao: 5 Hz).
    duty_cycle : float
        Fraction of each period that is on, in (0, 1]. [DEFAULT 0.5, spec 1.6.]
    phase : float
        rad; ``pi`` is anti-phase.
    baseline : float
        s, >= 0, between bursts (default 0).
    """

    pulse_width: float
    burst_frequency: float
    duty_cycle: float = 0.5
    phase: float = 0.0
    baseline: float = 0.0

    def __post_init__(self) -> None:
        v.nonnegative(self, "pulse_width")
        v.positive(self, "burst_frequency")
        v.in_half_open(self, "duty_cycle", 0.0, 1.0)
        v.finite(self, "phase")
        v.nonnegative(self, "baseline")

    def __call__(self, t: FloatArray) -> FloatArray:
        t = np.asarray(t, dtype=np.float64)
        cycle = np.mod(self.burst_frequency * t - self.phase / (2.0 * math.pi), 1.0)
        # Round the phase to 1e-12 cycles so that grid points on a burst edge fall on it.
        cycle = np.where(np.abs(cycle - 1.0) < 1e-12, 0.0, np.round(cycle, 12))
        return np.where(cycle < self.duty_cycle, float(self.pulse_width), float(self.baseline))


@dataclass(frozen=True, slots=True, kw_only=True)
class SampledTrain(AbstractPulseWidthTrain):
    """A user pulse-width array ``pulse_widths`` (s) on a time grid ``times`` (s).

    ``interpolation="previous"`` (default) holds each value until the next sample
    (pulse widths are set pulse by pulse); ``"linear"`` interpolates. Before
    ``times[0]`` and after ``times[-1]`` the pulse width is 0.
    """

    times: tuple[float, ...]
    pulse_widths: tuple[float, ...]
    interpolation: Literal["previous", "linear"] = "previous"

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=np.float64).reshape(-1)
        pw = np.asarray(self.pulse_widths, dtype=np.float64).reshape(-1)
        name = type(self).__name__
        if t.size < 1 or t.size != pw.size:
            raise SpecError(
                f"{name}: times and pulse_widths need the same length >= 1; "
                f"got {t.size}, {pw.size}"
            )
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise SpecError(f"{name}.times must be finite and strictly increasing")
        if not np.all(np.isfinite(pw)) or np.any(pw < 0):
            k = int(np.flatnonzero(~np.isfinite(pw) | (pw < 0))[0])
            raise SpecError(
                f"{name}.pulse_widths must be finite and >= 0; got {float(pw[k])!r} at sample {k}"
            )
        if self.interpolation not in ("previous", "linear"):
            raise SpecError(
                f"{name}.interpolation must be 'previous' or 'linear'; got {self.interpolation!r}"
            )
        object.__setattr__(self, "times", tuple(t.tolist()))
        object.__setattr__(self, "pulse_widths", tuple(pw.tolist()))

    def __call__(self, t: FloatArray) -> FloatArray:
        t = np.asarray(t, dtype=np.float64)
        ts = np.asarray(self.times)
        pw = np.asarray(self.pulse_widths)
        inside = (t >= ts[0]) & (t <= ts[-1])
        if self.interpolation == "linear":
            out = np.interp(t, ts, pw)
        else:
            idx = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ts.size - 1)
            out = pw[idx]
        return np.where(inside, out, 0.0)


def train_edges(train: AbstractPulseWidthTrain, t0: float, t1: float,
                fallback_step: float = 1e-3) -> FloatArray:
    """Times in about ``[t0, t1]`` (s) where a train's pulse width may jump or kink.

    None for a constant train; the burst edges of a square train; the samples of a
    sampled train; a uniform grid of ``fallback_step`` for any other train.
    """
    if isinstance(train, ConstantTrain):
        return np.zeros(0)
    if isinstance(train, SquareBurstTrain):
        f = train.burst_frequency
        shift = train.phase / (2.0 * math.pi)
        k0 = math.floor(f * t0 - shift) - 1
        k1 = math.ceil(f * t1 - shift) + 1
        ks = np.arange(k0, k1 + 1, dtype=np.float64)
        return np.concatenate([(ks + shift) / f, (ks + shift + train.duty_cycle) / f])
    if isinstance(train, SampledTrain):
        return np.asarray(train.times, dtype=np.float64)
    n = max(1, int(math.ceil((t1 - t0) / fallback_step)))
    return np.linspace(t0, t1, n + 1)


@dataclass(frozen=True, slots=True, kw_only=True)
class Stimulation:
    """Stimulation at some times: ``pulse_width`` (s), ``frequency`` (Hz), ``(..., n_muscles)``."""

    pulse_width: FloatArray
    frequency: FloatArray


@dataclass(frozen=True, slots=True, kw_only=True)
class StimulationProtocol:
    """Pulse-width trains and pulse frequencies per muscle.

    Attributes
    ----------
    muscle_names : tuple of str
        One name per stimulated channel, in output order.
    trains : tuple of AbstractPulseWidthTrain
        One pulse-width train per muscle.
    frequency : tuple of float
        Pulse frequency (Hz, >= 0) per muscle, constant in time.
    duration : float or None
        s; outside ``[0, duration)`` the pulse width is 0. None: unlimited.
    """

    muscle_names: tuple[str, ...]
    trains: tuple[AbstractPulseWidthTrain, ...]
    frequency: tuple[float, ...]
    duration: float | None = None

    def __post_init__(self) -> None:
        name = type(self).__name__
        object.__setattr__(self, "muscle_names", tuple(self.muscle_names))
        object.__setattr__(self, "trains", tuple(self.trains))
        try:
            arr = np.asarray(self.frequency, dtype=np.float64)
            freq = tuple(float(f) for f in np.broadcast_to(arr, (len(self.muscle_names),)))
        except (TypeError, ValueError):
            raise SpecError(
                f"{name}.frequency must be one number or one per muscle; got {self.frequency!r}"
            ) from None
        object.__setattr__(self, "frequency", freq)
        n = len(self.muscle_names)
        if len(set(self.muscle_names)) != n:
            raise SpecError(f"{name}.muscle_names has duplicates: {self.muscle_names!r}")
        if len(self.trains) != n:
            raise SpecError(f"{name}: {len(self.trains)} trains for {n} muscles")
        for m, tr in zip(self.muscle_names, self.trains):
            if not isinstance(tr, AbstractPulseWidthTrain):
                raise SpecError(
                    f"{name}.trains[{m!r}] must be an AbstractPulseWidthTrain; got {tr!r}"
                )
        for m, f in zip(self.muscle_names, freq):
            if not math.isfinite(f) or f < 0:
                raise SpecError(f"{name}.frequency[{m!r}] must be finite and >= 0 Hz; got {f!r}")
        if self.duration is not None:
            v.positive(self, "duration")

    @property
    def n_muscles(self) -> int:
        """Number of muscles."""
        return len(self.muscle_names)

    def muscle(self, name: str) -> int:
        """Column of muscle ``name``."""
        if name not in self.muscle_names:
            raise unknown("muscle", name, self.muscle_names)
        return self.muscle_names.index(name)

    def pulse_width(self, t: Any) -> FloatArray:
        """Pulse widths (s) at times ``t`` (s, any shape) → ``t.shape + (n_muscles,)``."""
        t = np.asarray(t, dtype=np.float64)
        if not self.trains:
            return np.zeros(t.shape + (0,))
        pw = np.stack([tr(t) for tr in self.trains], axis=-1)
        if self.duration is not None:
            on = (t >= 0.0) & (t < self.duration)
            pw = np.where(on[..., None], pw, 0.0)
        return pw

    def pulse_frequency(self, t: Any) -> FloatArray:
        """Pulse frequencies (Hz) at times ``t`` → ``t.shape + (n_muscles,)``."""
        t = np.asarray(t, dtype=np.float64)
        return np.broadcast_to(np.asarray(self.frequency), t.shape + (self.n_muscles,)).copy()

    def __call__(self, t: Any) -> Stimulation:
        """Pulse widths and frequencies at times ``t`` (s, any shape)."""
        return Stimulation(pulse_width=self.pulse_width(t), frequency=self.pulse_frequency(t))

    def time_grid(self, step: float = 1e-3) -> FloatArray:
        """``0, step, ..., duration`` (s); [DEFAULT step 1 ms, spec 1.6 max step]."""
        if self.duration is None:
            raise CarpusError("this protocol has no duration; build the time grid yourself")
        n = int(round(self.duration / step))
        return np.linspace(0.0, n * step, n + 1)

    @classmethod
    def yao2012(
        cls,
        muscle_names: Sequence[str] = ("ECRB", "ECU", "FCR", "FCU"),
        *,
        pulse_frequency: float = 20.0,
        burst_frequency: float = 5.0,
        duty_cycle: float = 0.5,
        ecrb_pulse_width: float = 300e-6,
        fcu_pulse_width: float = 400e-6,
        duration: float = 5.0,
    ) -> StimulationProtocol:
        """Yao et al. 2012 tremor protocol (spec 1.6).

        20 Hz pulses [PAPER]; ECRB at 300 us and FCU at 400 us in 5-Hz square bursts
        [PAPER], 50 % duty, anti-phase with ECRB on during the first half of each
        0.2-s period [DEFAULT: burst shape and phase lost]; other muscles (ECU, FCR)
        unstimulated; 5 s [PAPER]. ``muscle_names`` must contain ECRB and FCU.
        """
        names = tuple(muscle_names)
        for need in ("ECRB", "FCU"):
            if need not in names:
                raise SpecError(
                    f"StimulationProtocol.yao2012: muscle_names must include {need!r}; "
                    f"got {names!r}"
                )
        trains: list[AbstractPulseWidthTrain] = []
        burst = {"burst_frequency": burst_frequency, "duty_cycle": duty_cycle}
        for m in names:
            if m == "ECRB":
                trains.append(SquareBurstTrain(pulse_width=ecrb_pulse_width, phase=0.0, **burst))
            elif m == "FCU":
                trains.append(SquareBurstTrain(pulse_width=fcu_pulse_width, phase=math.pi, **burst))
            else:
                trains.append(ConstantTrain(pulse_width=0.0))
        return cls(
            muscle_names=names,
            trains=tuple(trains),
            frequency=(pulse_frequency,) * len(names),
            duration=duration,
        )


# --------------------------------------------------------------------------- FES muscle


@dataclass(frozen=True, slots=True, kw_only=True)
class FESResult(StatusMixin):
    """Result of :meth:`FESActivation.simulate`; arrays ``(n_t, n_muscles)``.

    Attributes
    ----------
    time : (n_t,) s
    muscle_names : tuple of str
    pulse_width : s; frequency : Hz (the protocol at ``time``).
    excitation : ``a_r a_f`` at ``time``.
    activation : calcium activation ``a``.
    fitness : fatigue state ``p`` in ``[p_min, 1]`` (1 without fatigue).
    status : (n_muscles,) int, per muscle: 0, or :attr:`~carpus.status.StatusCode.NOT_FINITE`
        where its excitation, activation or fitness holds a NaN or an infinity
        (:mod:`carpus.status`); message : one line per muscle; ok : all 0.
    """

    time: FloatArray
    muscle_names: tuple[str, ...]
    pulse_width: FloatArray
    frequency: FloatArray
    excitation: FloatArray
    activation: FloatArray
    fitness: FloatArray

    @property
    def status(self) -> NDArray[np.int64]:
        """(n_muscles,) 0 where the muscle's trajectory is finite."""
        return finite_status(self.excitation, self.activation, self.fitness)

    @property
    def message(self) -> tuple[str, ...]:
        """(n_muscles,) "ok" or what went wrong, per muscle."""
        return describe(self.status, detail=lambda k: f"muscle {self.muscle_names[k]!r}")

    @property
    def effective_activation(self) -> FloatArray:
        """``p a``, the activation scaled by fitness (what drives the muscle force)."""
        return self.fitness * self.activation


@numba.njit(cache=True)
def _fes_kernel(h: Any, u: Any, lam: Any, a0: Any, p0: Any, tau_a: float, tau_d: float,
                fatigue: bool, p_min: float, t_fat: float, t_rec: float) -> Any:  # pragma: no cover
    n_step, n_m = u.shape
    a_out = np.empty((n_step + 1, n_m))
    p_out = np.empty((n_step + 1, n_m))
    for m in range(n_m):
        a = a0[m]
        p = p0[m]
        a_out[0, m] = a
        p_out[0, m] = p
        for n in range(n_step):
            k = u[n, m] / tau_a + 1.0 / tau_d
            a_new = u[n, m] + (a - u[n, m]) * np.exp(-h[n] * k)
            if fatigue:
                x = 0.5 * (a + a_new) * lam[n, m]
                x = min(max(x, 0.0), 1.0)
                c = x / t_fat + (1.0 - x) / t_rec
                p_star = (p_min * x / t_fat + (1.0 - x) / t_rec) / c
                p = p_star + (p - p_star) * np.exp(-h[n] * c)
            a = a_new
            a_out[n + 1, m] = a
            p_out[n + 1, m] = p
    return a_out, p_out


@dataclass(frozen=True, slots=True, kw_only=True)
class FESActivation:
    """FES-driven muscle activation with fatigue (Yao 2012 / Zhang 2011; spec 1.5).

    Attributes
    ----------
    recruitment : RecruitmentCurve
    force_frequency : ForceFrequencyCurve
    calcium : FirstOrderActivation
        Calcium dynamics driven by ``u = a_r a_f`` (40/70 ms).
    fatigue : FatigueModel or None
        None disables fatigue (``p = 1``).
    """

    recruitment: RecruitmentCurve = field(default_factory=RecruitmentCurve)
    force_frequency: ForceFrequencyCurve = field(default_factory=ForceFrequencyCurve)
    calcium: FirstOrderActivation = field(default_factory=FirstOrderActivation)
    fatigue: FatigueModel | None = field(default_factory=FatigueModel)

    def __post_init__(self) -> None:
        name = type(self).__name__
        expected = {
            "recruitment": RecruitmentCurve,
            "force_frequency": ForceFrequencyCurve,
            "calcium": FirstOrderActivation,
        }
        for fname, cls in expected.items():
            value = getattr(self, fname)
            if not isinstance(value, cls):
                raise SpecError(f"{name}.{fname} must be a {cls.__name__}; got {value!r}")
        if self.fatigue is not None and not isinstance(self.fatigue, FatigueModel):
            raise SpecError(f"{name}.fatigue must be a FatigueModel or None; got {self.fatigue!r}")

    def excitation(self, pulse_width: FloatArray, frequency: FloatArray) -> FloatArray:
        """``u = a_r(PW) a_f(f)`` for pulse widths (s) and frequencies (Hz), broadcast."""
        return self.recruitment(pulse_width) * self.force_frequency(frequency)

    def derivative(
        self, a: FloatArray, p: FloatArray, pulse_width: FloatArray, frequency: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """``(da/dt, dp/dt)`` (1/s), broadcasting over all arguments (for custom ODE solvers)."""
        u = self.excitation(pulse_width, frequency)
        da = self.calcium.derivative(a, u)
        if self.fatigue is None:
            dp = np.zeros(np.broadcast_shapes(np.shape(a), np.shape(p), np.shape(u)))
        else:
            dp = self.fatigue.derivative(p, a, frequency)
        return da, dp

    def simulate(
        self, protocol: StimulationProtocol, t: Any, *, a0: Any = 0.0, p0: Any = 1.0
    ) -> FESResult:
        """Integrate activation and fatigue for a stimulation protocol on a time grid.

        Parameters
        ----------
        protocol : StimulationProtocol
        t : (n_t,) s, strictly increasing (spec 1.6: steps <= 1 ms).
        a0 : float or (n_muscles,)
            Initial activation in [0, 1] [DEFAULT 0, spec 1.6].
        p0 : float or (n_muscles,)
            Initial fitness in [p_min, 1] [DEFAULT 1].

        Notes
        -----
        The stimulation is sampled at the middle of each step and held over it, so
        a piecewise-constant protocol whose switching times lie on the grid is
        integrated exactly by the calcium step (exact exponential); fitness uses the
        mean activation of the step, again with an exact exponential step, which
        keeps ``p`` in ``[p_min, 1]`` for any step size.
        """
        if not isinstance(protocol, StimulationProtocol):
            raise CarpusError(
                f"protocol must be a StimulationProtocol; got {type(protocol).__name__}"
            )
        t = _time_grid(t)
        n_m = protocol.n_muscles
        a0 = np.broadcast_to(np.asarray(a0, dtype=np.float64), (n_m,)).copy()
        p0 = np.broadcast_to(np.asarray(p0, dtype=np.float64), (n_m,)).copy()
        if np.any(~np.isfinite(a0) | (a0 < 0) | (a0 > 1)):
            raise CarpusError(f"a0 must be in [0, 1]; got {a0!r}")
        p_lo = 0.0 if self.fatigue is None else self.fatigue.p_min
        if np.any(~np.isfinite(p0) | (p0 < p_lo) | (p0 > 1)):
            raise CarpusError(f"p0 must be in [{p_lo}, 1]; got {p0!r}")
        stim = protocol(t)
        t_mid = 0.5 * (t[:-1] + t[1:])
        mid = protocol(t_mid)
        u_mid = self.excitation(mid.pulse_width, mid.frequency)
        u_mid = np.ascontiguousarray(u_mid.reshape(-1, n_m))
        fat = self.fatigue
        lam = (np.ascontiguousarray(fat.frequency_factor(mid.frequency).reshape(-1, n_m))
               if fat is not None else np.zeros_like(u_mid))
        a, p = _fes_kernel(
            np.diff(t), u_mid, lam, a0, p0, self.calcium.tau_act, self.calcium.tau_deact,
            fat is not None,
            fat.p_min if fat else 0.0,
            fat.t_fat if fat else 1.0,
            fat.t_rec if fat else 1.0,
        )
        return FESResult(
            time=t,
            muscle_names=protocol.muscle_names,
            pulse_width=stim.pulse_width,
            frequency=stim.frequency,
            excitation=self.excitation(stim.pulse_width, stim.frequency),
            activation=a,
            fitness=p,
        )


#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"FESTrajectory": "FESResult"})
