"""Muscle excitations for forward dynamics: constant, tabulated, or from a Python callback.

Every open-loop kind reduces to knots ``(t_k, u_k)`` per muscle, interpolated
linearly (OpenSim's ``ControlLinear`` in a controls ``.sto``, and Yao's FES trains
between stimulation edges) or held (zero-order hold). The knots are also the
integrator's breakpoints, so no step straddles a kink of the excitation.

A :class:`CallbackControls` is closed loop: the simulation stops every
``1 / rate`` s, calls the function with the time and the current states of every
member, and holds what it returns until the next call.

Excitations outside a muscle's ``[min_activation, max_activation]`` (OpenSim's
``min_control``/``max_control``) are clamped as OpenSim clamps controls.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError, SpecError
from carpus.model import Model

__all__ = [
    "AbstractControls",
    "CallbackControls",
    "ConstantControls",
    "FESControls",
    "TableControls",
    "as_controls",
]

FloatArray = NDArray[np.float64]

LINEAR, HOLD = 0, 1


class AbstractControls(abc.ABC):
    """Excitations of a model's muscles over time."""

    @abc.abstractmethod
    def knots(self, model: Model, t_span: tuple[float, float]) -> tuple[FloatArray, FloatArray, int]:
        """``(t_k (n_k,), u_k (n_k, n_mus), mode)`` covering ``t_span``; mode LINEAR or HOLD."""


def _muscle_values(model: Model, values: Mapping[str, float], default: float,
                   what: str) -> FloatArray:
    u = np.full(model.n_muscles, float(default))
    for name, val in values.items():
        if name not in model.muscle_index:
            raise CarpusError(f"{what}: unknown muscle {name!r}; model {model.name!r} has "
                              f"{', '.join(model.muscle_names)}")
        u[model.muscle_index[name]] = float(val)
    if not np.all(np.isfinite(u)):
        bad = model.muscle_names[int(np.flatnonzero(~np.isfinite(u))[0])]
        raise CarpusError(f"{what}: excitation of {bad!r} must be finite; got {u[model.muscle(bad)]}")
    return u


@dataclass(frozen=True, slots=True, kw_only=True)
class ConstantControls(AbstractControls):
    """A constant excitation per muscle.

    Attributes
    ----------
    values : mapping muscle name -> excitation (unit-free).
    default : excitation of the muscles not named.
    """

    values: Mapping[str, float] = field(default_factory=dict)
    default: float = 0.0

    def knots(self, model: Model, t_span: tuple[float, float]) -> tuple[FloatArray, FloatArray, int]:
        u = _muscle_values(model, self.values, self.default, "ConstantControls")
        return np.array([t_span[0]]), u[None, :], HOLD


@dataclass(frozen=True, slots=True, kw_only=True)
class TableControls(AbstractControls):
    """Excitations sampled at times, interpolated linearly (or held).

    Attributes
    ----------
    time : (n_k,) s, strictly increasing.
    values : (n_k, n_col) excitations.
    names : n_col muscle names (columns of an OpenSim controls ``.sto``).
    default : excitation of the model's muscles without a column.
    hold : zero-order hold instead of linear interpolation (the last row then holds
        to the end of the simulation).
    source : where the table came from (for error messages), e.g. a file name.
    """

    time: FloatArray
    values: FloatArray
    names: tuple[str, ...]
    default: float = 0.0
    hold: bool = False
    source: str = "controls table"

    def __post_init__(self) -> None:
        t = np.array(self.time, dtype=np.float64)
        v = np.array(self.values, dtype=np.float64)
        if t.ndim != 1 or t.size == 0:
            raise CarpusError(f"{self.source}: time must be a non-empty column; got shape {t.shape}")
        if v.shape != (t.size, len(self.names)):
            raise CarpusError(f"{self.source}: values must have shape ({t.size}, {len(self.names)});"
                              f" got {v.shape}")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise CarpusError(f"{self.source}: time must increase; row {k + 1} has t={t[k + 1]} "
                              f"after t={t[k]}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            r, c = np.argwhere(~np.isfinite(np.column_stack([t, v])))[0]
            col = "time" if c == 0 else self.names[c - 1]
            raise CarpusError(f"{self.source}: column {col!r}, row {r}: value is not finite")
        t.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "names", tuple(self.names))

    def knots(self, model: Model, t_span: tuple[float, float]) -> tuple[FloatArray, FloatArray, int]:
        unknown_names = [n for n in self.names if n not in model.muscle_index]
        if unknown_names:
            raise CarpusError(f"{self.source}: column {unknown_names[0]!r} names no muscle of model "
                              f"{model.name!r} ({', '.join(model.muscle_names)})")
        lo, hi = float(self.time[0]), float(self.time[-1])
        tol = 1e-9 * max(1.0, abs(t_span[1]))
        # a held table keeps its last row; an interpolated one must reach the end
        if lo > t_span[0] + tol or (not self.hold and hi < t_span[1] - tol):
            raise CarpusError(f"{self.source}: the table covers t = {lo:g}..{hi:g} s but the "
                              f"simulation runs t = {t_span[0]:g}..{t_span[1]:g} s")
        u = np.tile(_muscle_values(model, {}, self.default, self.source), (self.time.size, 1))
        for c, name in enumerate(self.names):
            u[:, model.muscle_index[name]] = self.values[:, c]
        return self.time.copy(), u, HOLD if self.hold else LINEAR


@dataclass(frozen=True, slots=True, kw_only=True)
class CallbackControls(AbstractControls):
    """Closed-loop excitations from a Python function, called at a fixed rate.

    Attributes
    ----------
    function : ``function(t, states) -> excitations``. ``t`` is the time (s);
        ``states`` a :class:`carpus.dynamics.forward.MemberStates` of every member
        (``q``, ``qdot`` (N, n_dof) rad, rad/s, ``activation``, ``fiber_length``
        (N, n_mus)); it returns excitations of shape (N, n_mus) or (n_mus,). They
        are held until the next call (zero-order hold, as a digital controller).
    rate : calls per second (Hz), > 0.
    initial : excitations before the first call is made, by muscle name.
    default : for muscles not in ``initial``.
    """

    function: Callable[..., Any]
    rate: float
    initial: Mapping[str, float] = field(default_factory=dict)
    default: float = 0.0

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise SpecError(f"CallbackControls.function must be callable; got {self.function!r}")
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise SpecError(f"CallbackControls.rate must be > 0 Hz; got {self.rate!r}")

    def knots(self, model: Model, t_span: tuple[float, float]) -> tuple[FloatArray, FloatArray, int]:
        u = _muscle_values(model, self.initial, self.default, "CallbackControls")
        return np.array([t_span[0]]), u[None, :], HOLD

    def call(self, model: Model, t: float, states: Any, n_members: int) -> FloatArray:
        """The callback's excitations, checked, as (n_members, n_mus)."""
        try:
            out = np.asarray(self.function(t, states), dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise CarpusError(f"CallbackControls: the function's result at t={t:g} s is not "
                              f"numeric: {exc}") from None
        if out.shape == (model.n_muscles,):
            out = np.broadcast_to(out, (n_members, model.n_muscles))
        if out.shape != (n_members, model.n_muscles):
            raise CarpusError(f"CallbackControls: the function returned shape {out.shape} at "
                              f"t={t:g} s; expected ({n_members}, {model.n_muscles}) or "
                              f"({model.n_muscles},)")
        if not np.all(np.isfinite(out)):
            raise CarpusError(f"CallbackControls: the function returned a non-finite excitation "
                              f"at t={t:g} s")
        return np.ascontiguousarray(out)


@dataclass(frozen=True, slots=True, kw_only=True)
class FESControls(AbstractControls):
    """Excitations from an FES protocol through Yao's FES activation model.

    ``u = a_r(PW) a_f(f)`` (Yao 2012 eqs. 5-6; spec 1.5) per stimulated muscle, held
    between the protocol's edges (burst onsets and offsets, samples), and
    ``default`` for the muscles the protocol does not stimulate. The muscle's own
    activation dynamics then turn ``u`` into activation (for Yao's muscles, the
    calcium dynamics of ``fes.calcium``; for an OpenSim file's, its class's).

    Attributes
    ----------
    protocol : :class:`carpus.activation.fes.StimulationProtocol`
    fes : :class:`carpus.activation.fes.FESActivation` (recruitment and force-frequency
        curves; with its ``fatigue`` set, :func:`carpus.simulate` integrates Yao's
        fitness ``p`` of each stimulated muscle, which scales its active force).
    default : excitation of the unstimulated muscles; None (default): each muscle's
        lower control limit (``min_activation``, OpenSim's ``min_control``). The
        excitations are raised to that limit, as OpenSim would clamp them.

    Departures
    ----------
    Sampled trains are held at each sample's value (zero-order hold), not
    interpolated. The pulses themselves are not resolved: only the pulse frequency
    enters, through ``a_f(f)`` and the fatigue's ``lambda(f)`` (as in Yao 2012).
    """

    protocol: Any
    fes: Any = None
    default: float | None = None

    def knots(self, model: Model, t_span: tuple[float, float]) -> tuple[FloatArray, FloatArray, int]:
        from carpus.activation.fes import FESActivation, train_edges

        fes = FESActivation() if self.fes is None else self.fes
        t0, t1 = t_span
        edges = [np.array([t0])]
        if self.protocol.duration is not None:
            edges.append(np.array([0.0, self.protocol.duration]))
        for tr in self.protocol.trains:
            edges.append(train_edges(tr, t0, t1, 1e-3))
        k = np.unique(np.concatenate(edges))
        k = k[(k >= t0) & (k < t1)]
        keep = np.concatenate([[True], np.diff(k) > 1e-9])
        k = k[keep]
        k[0] = t0
        mid = np.append(0.5 * (k[:-1] + k[1:]), 0.5 * (k[-1] + t1))
        stim = self.protocol(mid)
        floor = np.asarray(model.min_activation, dtype=np.float64)
        base = floor if self.default is None else \
            _muscle_values(model, {}, self.default, "FESControls")
        u = np.tile(base, (k.size, 1))
        exc = fes.excitation(stim.pulse_width, stim.frequency)
        for c, name in enumerate(self.protocol.muscle_names):
            if name not in model.muscle_index:
                raise CarpusError(f"FESControls: the protocol stimulates {name!r}, which model "
                                  f"{model.name!r} does not have ({', '.join(model.muscle_names)})")
            i = model.muscle_index[name]
            u[:, i] = exc[:, c] if self.default is not None else np.maximum(exc[:, c], floor[i])
        return k, u, HOLD


def as_controls(controls: Any) -> AbstractControls:
    """Controls from a record, a mapping of constant excitations, or None (all zero)."""
    if controls is None:
        return ConstantControls()
    if isinstance(controls, AbstractControls):
        return controls
    if isinstance(controls, Mapping):
        return ConstantControls(values=dict(controls))
    raise SpecError("controls must be ConstantControls, TableControls, CallbackControls, a "
                    f"mapping muscle -> excitation, or None; got {type(controls).__name__}")
