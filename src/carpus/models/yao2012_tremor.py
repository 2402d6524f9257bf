"""Yao 2012's FES tremor as a configuration of the forward-dynamics core.

The ``skeleton="decoupled"`` model of :func:`carpus.models.yao2012.yao2012_spec`
(three uncoupled hinges of inertia ``J_FE``, ``J_RUD``, ``J_PS``, Yao's curves, rigid
tendons, Edrich passive moments, the hand's weight on RUD) under
:class:`carpus.dynamics.controls.FESControls` with Yao's FES model
(:func:`carpus.models.yao2012.fes_activation`: recruitment, force-frequency, calcium
dynamics and fatigue), integrated by :func:`carpus.simulate`. There is no Yao-only
right-hand side: the same core runs OpenSim models (``carpus tremor --model PATH.osim``).

:func:`simulate_yao2012` adds what a tremor study needs on top of the core: parameter
records (one, a sequence, or per-member overrides), one protocol or one per member,
output on a fixed grid, a divergence guard on the angles, and the moments of the
record :class:`carpus.dynamics.tremor.TremorResult`.

Departures from the published model
-----------------------------------
Yao integrated in Simulink (solver unknown). Here fatigue and calcium dynamics are
integrated with the mechanics in one error-controlled Dormand-Prince 5(4) system,
stepping exactly across every burst edge. The FES pulses are not resolved: only the
pulse frequency enters, through ``a_f(f)`` and ``lambda(f)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal

import numpy as np

from carpus._readonly import frozen
from carpus._types import FloatArray
from carpus.errors import CarpusError, SpecError
from carpus.models.yao2012 import (
    COORDINATES,
    Yao2012Parameters,
    fes_activation,
    with_overrides,
    yao2012_spec,
)

__all__ = ["simulate_yao2012", "yao2012_tremor_model"]


#: Status of a member whose angle left ``[-max_angle, max_angle]``.
STATUS_ANGLE_LIMIT = -1


def yao2012_tremor_model(params: Yao2012Parameters | None = None,
                         moment_arms: Literal["constant", "monsabert2018"] = "constant") -> Any:
    """The compiled ``skeleton="decoupled"`` Yao 2012 model that :func:`simulate_yao2012` runs."""
    from carpus.compiler import compile

    return compile(yao2012_spec(params or Yao2012Parameters(), moment_arms=moment_arms,
                                skeleton="decoupled"))


def _listify(x: Any, kind: type | tuple[type, ...], what: str) -> tuple[list[Any], bool]:
    if x is None or isinstance(x, kind):
        return [x], False
    if isinstance(x, Sequence) and not isinstance(x, str):
        items = list(x)
        if not items:
            raise SpecError(f"simulate_yao2012: {what} is an empty sequence")
        return items, True
    names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
    raise SpecError(f"simulate_yao2012: {what} must be a {names} or a sequence of them; got "
                    f"{type(x).__name__}")


def _output_times(t0: float, t1: float, t_eval: Any, output_step: float) -> FloatArray:
    if t_eval is None:
        if not (math.isfinite(output_step) and output_step > 0):
            raise SpecError(f"simulate_yao2012: output_step must be > 0 s; got {output_step!r}")
        n = int(math.floor((t1 - t0) / output_step + 1e-9))
        t_out = t0 + output_step * np.arange(n + 1)
        if t_out[-1] < t1 - 1e-12:
            t_out = np.append(t_out, t1)
        return t_out
    t_out = np.asarray(t_eval, dtype=np.float64).reshape(-1)
    if (t_out.size < 2 or not np.all(np.isfinite(t_out)) or np.any(np.diff(t_out) <= 0)
            or t_out[0] != t0 or t_out[-1] > t1):
        raise SpecError("simulate_yao2012: t_eval must increase strictly from t0 and stay within "
                        "t_span, with at least 2 times")
    return t_out


def _group_key(model: Any, p: Yao2012Parameters, protocol: Any) -> tuple:
    """Members that one core call can share: the same muscle paths (geometry) and the
    same fatigued muscles."""
    geometry = tuple((type(s).__name__, tuple(np.asarray(getattr(s, f)).tobytes()
                                                for f in ("muscles", "exponents", "coefficients")))
                     for s in model.paths)
    stimulated = () if protocol is None else tuple(protocol.muscle_names)
    return geometry, p.fatigue != 0.0, stimulated


def simulate_yao2012(
    params: Yao2012Parameters | Sequence[Yao2012Parameters] | None = None,
    protocol: Any = None,
    t_span: tuple[float, float] = (0.0, 5.0),
    x0: Any = None,
    *,
    batch: Sequence[Mapping[str, float]] | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-6,
    moment_arms: Literal["constant", "monsabert2018"] = "constant",
    t_eval: Any = None,
    output_step: float = 1e-3,
    max_step: float = 0.02,
    fixed_step: float = 0.0,
    integrator: str = "explicit",
    max_angle: float = 2.0 * math.pi,
    max_steps: int = 10_000_000,
    threads: int | None = None,
    on_failure: Literal["raise", "report"] = "raise",
    progress: Callable[[int, int, Mapping[str, Any]], None] | None = None,
) -> Any:
    """Yao 2012's FES tremor (spec 1.1-1.6) on the forward-dynamics core, one run or a batch.

    Parameters
    ----------
    params : Yao2012Parameters, a sequence of N of them, or None (the documented ones).
    protocol : :class:`carpus.activation.fes.StimulationProtocol`, a sequence of N, or
        None (no stimulation). Muscles it does not name are unstimulated.
    t_span : (t0, t1) s.
    x0 : :class:`carpus.State` (q, qdot, activation, fitness) or N of them; default at
        rest at q = 0 with activations 0 and fitness 1 (spec 1.6).
    batch : N mappings of :class:`Yao2012Parameters` field overrides applied to
        ``params`` (names checked), e.g. a study's samples.
    rtol, atol : tolerances of the error control (rad, rad/s, unit-free states).
    moment_arms : "constant" (Yao) or "monsabert2018" (see :func:`yao2012_spec`).
    t_eval : (n_t,) s output times from t0, increasing; default every ``output_step``.
    max_step : s, largest step. fixed_step : s; > 0 steps without error control
        (convergence studies).
    integrator : "explicit" (Dormand-Prince 5(4), default), "explicit8" (DOP853) or
        "implicit" (Radau IIA 5: for large joint damping, which makes the light rotors
        stiff; the explicit method stops there and says so).
    max_angle : rad; a member whose angle leaves ``[-max_angle, max_angle]`` has diverged.
    max_steps : cap on attempted steps per member.
    threads : worker threads for batches (default: the machine's cores).
    on_failure : "raise" (default): a member that fails raises, naming the member,
        the time and its state; "report": it gets a status and message, and NaN rows
        after the time it reached, while the others run on.
    progress : ``progress(done, total, info)`` after each member.

    Returns
    -------
    TremorResult
        Leading axis ``N`` when any of ``params``, ``protocol``, ``x0`` or ``batch`` is
        a batch (length-1 inputs broadcast), else none.

    Raises
    ------
    SpecError
        Bad input (batch sizes that do not match, an unknown parameter or muscle).
    CarpusError
        With ``on_failure="raise"``: a member that diverged or failed.
    """
    from carpus.dynamics import integrators as I
    from carpus.dynamics.controls import FESControls
    from carpus.dynamics.forward import simulate
    from carpus.dynamics.passive import CosineMoment
    from carpus.dynamics.tremor import TremorResult
    from carpus.geometry.paths import moment_arms as arms_of
    from carpus.state import State

    if on_failure not in ("raise", "report"):
        raise SpecError(f"simulate_yao2012: on_failure must be 'raise' or 'report'; got "
                        f"{on_failure!r}")
    bases, b1 = _listify(params, Yao2012Parameters, "params")
    from carpus.activation.fes import StimulationProtocol

    protocols, b2 = _listify(protocol, StimulationProtocol, "protocol")
    overrides = [{}] if batch is None else [dict(o) for o in batch]
    if batch is not None and not overrides:
        raise SpecError("simulate_yao2012: batch is empty")
    starts, b4 = _listify(x0, State, "x0")
    sizes = {len(bases), len(protocols), len(overrides), len(starts)} - {1}
    if len(sizes) > 1:
        raise SpecError(f"simulate_yao2012: batch sizes do not match: {sorted(sizes)}")
    n = sizes.pop() if sizes else 1
    batched = b1 or b2 or b4 or batch is not None
    pick = lambda lst, k: lst[k if len(lst) > 1 else 0]

    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise SpecError(f"simulate_yao2012: t_span must be (t0, t1) in s; got {t_span!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1)) or t1 <= t0:
        raise SpecError(f"simulate_yao2012: t_span must be finite with t1 > t0; got {t_span!r}")
    if not (math.isfinite(max_angle) and max_angle > 0):
        raise SpecError(f"simulate_yao2012: max_angle must be > 0 rad; got {max_angle!r}")
    t_out = _output_times(t0, t1, t_eval, output_step)
    try:
        settings = I.settings_for(integrator, rtol=rtol, atol=atol, max_step=max_step,
                                  max_steps=max_steps, fixed_step=fixed_step)
    except CarpusError as exc:
        raise SpecError(f"simulate_yao2012: {exc}") from None

    member_params = [with_overrides(pick(bases, k) or Yao2012Parameters(), pick(overrides, k))
                     if pick(overrides, k) else (pick(bases, k) or Yao2012Parameters())
                     for k in range(n)]
    models: dict[Yao2012Parameters, Any] = {}
    for p in member_params:
        if p not in models:
            models[p] = yao2012_tremor_model(p, moment_arms)
    groups: dict[tuple, list[int]] = {}
    for k, p in enumerate(member_params):
        groups.setdefault(_group_key(models[p], p, pick(protocols, k)), []).append(k)

    first = models[member_params[0]]
    n_t, n_dof, n_mus = t_out.size, first.n_dof, first.n_muscles
    fields = {name: np.full((n, n_t, width), np.nan) for name, width in (
        ("angles", n_dof), ("velocities", n_dof), ("accelerations", n_dof),
        ("activations", n_mus), ("fatigue", n_mus), ("pulse_width", n_mus), ("forces", n_mus),
        ("active_moments", n_dof), ("passive_moments", n_dof), ("gravity_moments", n_dof))}
    counts = {name: np.zeros(n, np.int64) for name in ("n_steps", "n_rejected", "n_rhs", "status")}
    t_reached = np.full(n, t0)
    messages = ["ok"] * n
    done = [0]

    def report(d: int, total: int, info: Mapping[str, Any]) -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], n, info)

    for idx in groups.values():
        ms = [models[member_params[k]] for k in idx]
        controls = []
        for k in idx:
            prot = pick(protocols, k)
            controls.append(FESControls(protocol=prot, fes=fes_activation(member_params[k]),
                                        default=0.0) if prot is not None else None)
        x0s = [pick(starts, k) or State(q=np.zeros(n_dof), qdot=np.zeros(n_dof),
                                        activation=np.zeros(n_mus)) for k in idx]
        sim = simulate(ms if len(ms) > 1 else ms[0], controls if len(controls) > 1 else controls[0],
                       (t0, t1), x0s if len(x0s) > 1 else x0s[0], t_out=t_out,
                       settings=settings, threads=threads, progress=report)
        rows = np.searchsorted(sim.t, t_out)
        for g, k in enumerate(idx):
            model, p = ms[g], member_params[k]
            q, qd = sim.q[g][rows], sim.qdot[g][rows]
            forces = sim.tendon_force[g][rows]
            reached = np.all(np.isfinite(q), axis=1)
            qs, qds = np.where(reached[:, None], q, 0.0), np.where(reached[:, None], qd, 0.0)
            active = np.einsum("tmj,tm->tj", arms_of(model, qs), np.where(reached[:, None],
                                                                           forces, 0.0))
            passive = np.zeros_like(q)
            gravity = np.zeros_like(q)
            for pm in model.passive_moments:
                j = model.coordinate(pm.coordinate)
                target = gravity if isinstance(pm, CosineMoment) else passive
                target[:, j] += pm.moment(qs[:, j], qds[:, j])
            prot = pick(protocols, k)
            pw = np.zeros((n_t, n_mus))
            if prot is not None:
                stim = prot.pulse_width(t_out)
                for c, name in enumerate(prot.muscle_names):
                    pw[:, model.muscle(name)] = stim[:, c]
            nan = ~reached[:, None]
            for name, arr in (("angles", q), ("velocities", qd),
                              ("accelerations", sim.qddot[g][rows]),
                              ("activations", sim.activation[g][rows]),
                              ("fatigue", sim.fitness[g][rows]), ("pulse_width", pw),
                              ("forces", forces), ("active_moments", active),
                              ("passive_moments", passive), ("gravity_moments", gravity)):
                fields[name][k] = np.where(nan, np.nan, arr)
            counts["n_steps"][k] = sim.n_steps[g]
            counts["n_rejected"][k] = sim.n_rejected[g]
            counts["n_rhs"][k] = sim.n_rhs[g]
            counts["status"][k] = sim.status[g]
            t_reached[k] = sim.t_reached[g]
            messages[k] = sim.message[g]
            beyond = np.flatnonzero(np.any(np.abs(q) > max_angle, axis=1))
            cut = int(beyond[0]) if beyond.size else -1
            if cut >= 0 and (counts["status"][k] == 0 or t_out[cut] < t_reached[k]):
                counts["status"][k] = STATUS_ANGLE_LIMIT
                t_reached[k] = t_out[cut - 1] if cut else t0
                messages[k] = (f"an angle beyond {max_angle:g} rad at t = {t_out[cut]:.6g} s "
                               f"({np.round(np.rad2deg(q[cut]), 1).tolist()} deg)")
                for name in fields:
                    fields[name][k, cut:] = np.nan
    bad = np.flatnonzero(counts["status"] != 0)
    if bad.size and on_failure == "raise":
        k = int(bad[0])
        last = int(np.searchsorted(t_out, t_reached[k], side="right")) - 1
        state = fields["angles"][k, max(last, 0)]
        raise CarpusError(
            f"yao2012 simulation diverged ({messages[k]}) for member {k} at t = "
            f"{t_reached[k]:.6g} s: angles (deg) {np.round(np.rad2deg(state), 3).tolist()}, "
            f"activations {np.round(fields['activations'][k, max(last, 0)], 4).tolist()}")
    out: dict[str, Any] = {**fields, **counts, "t_reached": t_reached}
    if not batched:
        out = {key: v[0] for key, v in out.items()}
    return TremorResult(time=frozen(t_out, dtype=None), coordinate_names=COORDINATES,
                        muscle_names=first.muscle_names,
                        message=tuple(messages[:1] if not batched else messages),
                        **{key: frozen(np.asarray(v), dtype=None) for key, v in out.items()})
