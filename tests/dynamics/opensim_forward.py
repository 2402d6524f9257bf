"""OpenSim 4.6 forward-dynamics reference runs: the oracle and the speed baseline.

carpus's forward dynamics are checked against OpenSim's ``Manager`` on
``wrist_hand_wrist6.osim`` (and on variants of it with other muscle classes on the same
paths). This module runs OpenSim and returns what it computed as a frozen
:class:`OpenSimRun`; it is imported by tests (``tests/`` is on pytest's pythonpath:
``from dynamics.opensim_forward import opensim_forward``) and by benchmarks (add
``tests/`` to ``sys.path``). Nothing here calls carpus's dynamics: the numbers are
OpenSim's own.

What a run does (OpenSim classes in ``OpenSim/Simulation/Manager/Manager.cpp``,
``OpenSim/Simulation/Control/PrescribedController.cpp``):

1. Load the ``.osim`` file. When the muscles are replaced (``muscle_class``), removed
   (``remove_muscles``) or gravity changed, the modified model is written to
   ``workdir`` with ``printToXML`` and *that* file is loaded and run, so that carpus
   can read the very same file (``OpenSimRun.model_file``).
2. A ``PrescribedController`` gives every muscle a ``Constant`` excitation: the named
   value or ``default_excitation``. OpenSim 4.6 does not clamp a control to the
   muscle's ``[min_control, max_control]`` (``Muscle::getExcitation`` returns the raw
   control); what the activation dynamics then do is the muscle class's own business:
   ``Schutte1993Muscle_Deprecated`` follows the raw excitation (an excitation of 1.5
   drives its activation to 1.5, one of -0.3 below zero). ``OpenSimRun.excitation``
   holds what OpenSim reports as the excitation at t = 0.
3. Initial state: the default pose, or ``q0_deg`` on the free coordinates (unlocked and
   not the dependent coordinate of a ``CoordinateCouplerConstraint``); speeds 0, or
   ``qdot0_deg``. The coupled (dependent) coordinates and their speeds are set from the
   coupler functions exactly (``q_d = s f(q_i)``, ``u_d = s f'(q_i) u_i``), not by
   ``Model::assemble``, whose default tolerance leaves errors of ~6e-7 rad. Each
   muscle's activation is set to its excitation (``Muscle::setActivation``), then
   ``Model::equilibrateMuscles``.
4. ``Manager`` with the integrator method set explicitly, *then* the accuracy (setting
   the method makes a new integrator with default settings), ``initialize`` and one
   ``integrate(duration)`` call, timed alone (``wall_time_s``; loading, controller,
   ``initSystem``, equilibrium and ``Manager.initialize`` are ``setup_time_s``).
   The Manager keeps its defaults otherwise: it records the state after every
   internal step (``getStatesTable``; in 4.6 the table needs ``setWriteToStorage``
   left on).
5. Resampling at ``report_interval``: OpenSim reports at its own steps (up to ~5 ms
   apart at accuracy 1e-8). At each reported step the state derivatives are evaluated
   by OpenSim (``realizeAcceleration``, ``getStateVariableDerivativeValue``) and every
   state variable is interpolated by a cubic Hermite spline through the values and
   derivatives, accurate to O(h^4); tendon forces and energies are then computed by
   OpenSim at the resampled states (``realizeDynamics``).

Departures: ``n_steps`` counts the steps the Manager returned (the states table's rows
less the initial one); the SimTK integrator's own counters (steps attempted, number of
realizations) are not reachable from OpenSim's Python bindings (``getIntegrator`` gives
an opaque SWIG pointer). Only the ``Manager``'s ``integrate`` call is in
``wall_time_s``; OpenSim also prints nothing during it here (its logger is set to
``Error`` for the run and restored afterwards, and its file sink removed, so no
``opensim.log`` is written into the working folder).
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from carpus.errors import CarpusError, unknown

__all__ = [
    "INTEGRATORS",
    "MUSCLE_CLASSES",
    "OpenSimRun",
    "free_coordinates",
    "opensim_forward",
    "write_muscle_variant",
]

#: Muscle classes a variant can use (OpenSim class names).
MUSCLE_CLASSES: tuple[str, ...] = (
    "Thelen2003Muscle", "Millard2012EquilibriumMuscle", "DeGrooteFregly2016Muscle")

#: ``Manager.IntegratorMethod`` names accepted by :func:`opensim_forward` (those that
#: OpenSim 4.6's Python API exposes; RungeKuttaMerson is OpenSim's default).
INTEGRATORS: tuple[str, ...] = (
    "RungeKuttaMerson", "RungeKuttaFeldberg", "RungeKutta3", "RungeKutta2", "CPodes",
    "SemiExplicitEuler2", "Verlet", "ExplicitEuler")

_FloatArray = NDArray[np.float64]


def _ro(a: Any) -> _FloatArray:
    arr = np.array(a, dtype=np.float64, order="C")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True, kw_only=True)
class OpenSimRun:
    """One OpenSim forward simulation, resampled on a uniform time grid.

    Attributes
    ----------
    t : (n_t,) s
        Uniform grid ``0, report_interval, ..., duration``.
    q : (n_t, n_free) deg
        Free coordinates (unlocked, not coupled), in the order of ``coordinate_names``.
    qdot : (n_t, n_free) deg/s
        Their speeds.
    coordinate_names : (n_free,)
        Free coordinate names, in OpenSim's CoordinateSet order.
    muscle_names : (n_mus,)
        Muscle names, in OpenSim's muscle order (empty with ``remove_muscles``).
    muscle_class : (n_mus,)
        OpenSim concrete class of each muscle as run.
    excitation : (n_mus,)
        Excitation OpenSim reports at t = 0 (``Muscle::getExcitation``), unclamped.
    activation : (n_t, n_mus)
        Activation state (``Muscle::getActivation`` where a class has none).
    fiber_length : (n_t, n_mus) m
        Fibre-length state; NaN for muscles without that state (e.g. DeGroote-Fregly,
        whose state is the normalised tendon force).
    tendon_force : (n_t, n_mus) N
        ``Muscle::getTendonForce`` at the resampled states.
    kinetic_energy, potential_energy : (n_t,) J
        ``Model::calcKineticEnergy`` / ``calcPotentialEnergy`` (gravity, plus the muscles'
        elastic energy where a class implements it) at the resampled states; their sum
        is conserved when there are no muscles. ``potential_energy`` is all NaN when
        OpenSim cannot compute it: ``Schutte1993Muscle_Deprecated`` raises "NOT
        IMPLEMENTED".
    step_times : (n_steps + 1,) s
        Times of the states the Manager recorded (its internal steps).
    wall_time_s : s
        Wall-clock time of the ``Manager.integrate`` call alone.
    cpu_time_s : s
        Process CPU time of the same call (a check on a shared machine).
    setup_time_s : s
        Loading the file run, controller, ``initSystem``, initial state, muscle
        equilibrium and ``Manager.initialize``.
    n_steps :
        Internal steps the Manager returned.
    model_file :
        The ``.osim`` file actually run.
    integrator, accuracy, duration :
        The integrator settings.
    """

    t: _FloatArray
    q: _FloatArray
    qdot: _FloatArray
    coordinate_names: tuple[str, ...]
    muscle_names: tuple[str, ...]
    muscle_class: tuple[str, ...]
    excitation: _FloatArray
    activation: _FloatArray
    fiber_length: _FloatArray
    tendon_force: _FloatArray
    kinetic_energy: _FloatArray
    potential_energy: _FloatArray
    step_times: _FloatArray
    wall_time_s: float
    cpu_time_s: float
    setup_time_s: float
    n_steps: int
    model_file: Path
    integrator: str
    accuracy: float
    duration: float = field(default=1.0)

    def __post_init__(self) -> None:
        n_t, n_free, n_mus = len(self.t), len(self.coordinate_names), len(self.muscle_names)
        shapes = {"q": (n_t, n_free), "qdot": (n_t, n_free), "activation": (n_t, n_mus),
                  "fiber_length": (n_t, n_mus), "tendon_force": (n_t, n_mus),
                  "kinetic_energy": (n_t,), "potential_energy": (n_t,),
                  "excitation": (n_mus,)}
        for name, shape in shapes.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise CarpusError(f"OpenSimRun.{name}: shape {got}, expected {shape}")
        if len(self.muscle_class) != n_mus:
            raise CarpusError(f"OpenSimRun.muscle_class: {len(self.muscle_class)} entries "
                              f"for {n_mus} muscles")
        for name in ("wall_time_s", "cpu_time_s", "setup_time_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise CarpusError(f"OpenSimRun.{name}: {v!r} is not a time")

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second of ``integrate``."""
        return self.duration / self.wall_time_s

    @property
    def total_energy(self) -> _FloatArray:
        """``kinetic_energy + potential_energy``, (n_t,) J."""
        return self.kinetic_energy + self.potential_energy

    def coordinate(self, name: str) -> _FloatArray:
        """The trajectory of one free coordinate, (n_t,) deg."""
        if name not in self.coordinate_names:
            raise unknown("coordinate", name, self.coordinate_names)
        return self.q[:, self.coordinate_names.index(name)]

    def at(self, time_s: float) -> dict[str, float]:
        """Free coordinates (deg) at a grid time (nearest sample, which must be within 1e-9 s)."""
        k = int(np.argmin(np.abs(self.t - time_s)))
        if abs(self.t[k] - time_s) > 1e-9:
            raise CarpusError(f"time {time_s!r} s is not on the report grid (step {self.t[1]:g} s)")
        return {n: float(self.q[k, i]) for i, n in enumerate(self.coordinate_names)}


# --------------------------------------------------------------------------- helpers


def _osim() -> Any:
    import opensim as osim  # the caller skips when it is missing

    return osim


@contextmanager
def _quiet(osim: Any) -> Iterator[None]:
    """No opensim.log in the working folder; OpenSim's console at Error during the run."""
    osim.Logger.removeFileSink()
    level = osim.Logger.getLevelString()
    osim.Logger.setLevelString("Error")
    try:
        yield
    finally:
        osim.Logger.setLevelString(level)


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise CarpusError(f"opensim_forward: {name} must be a positive number, got {value!r}")
    return v


def _finite_map(name: str, values: Mapping[str, float] | None) -> dict[str, float]:
    out: dict[str, float] = {}
    for key, value in (values or {}).items():
        v = float(value)
        if not math.isfinite(v):
            raise CarpusError(f"opensim_forward: {name}[{key!r}] = {value!r} is not finite")
        out[str(key)] = v
    return out


def _check_class(where: str, muscle_class: str | None) -> None:
    if muscle_class is not None and muscle_class not in MUSCLE_CLASSES:
        raise CarpusError(f"{where}: muscle_class {muscle_class!r} is not one of "
                          f"{', '.join(MUSCLE_CLASSES)}")


def _muscles(model: Any) -> list[Any]:
    ms = model.getMuscles()
    return [ms.get(i) for i in range(ms.getSize())]


def _replace_muscles(osim: Any, model: Any, muscle_class: str) -> None:
    """Replace every muscle of ``model`` by a ``muscle_class`` on the same path.

    Copied: name, appliesForce, max_isometric_force, optimal_fiber_length,
    tendon_slack_length, pennation_angle_at_optimal, max_contraction_velocity,
    optimal_force (not for DeGrooteFregly2016Muscle, which ignores it and refuses a
    value other than its default), min/max_control and the whole GeometryPath (path
    points, conditional points, wraps). Everything else keeps the new class's OpenSim
    defaults. The muscle order is kept (all muscles are removed, then added back in
    order, after any other force).
    """
    _check_class("replace_muscles", muscle_class)
    new = []
    for mus in _muscles(model):
        m = getattr(osim, muscle_class)()
        m.setName(mus.getName())
        m.set_appliesForce(mus.get_appliesForce())
        m.setMaxIsometricForce(mus.getMaxIsometricForce())
        m.setOptimalFiberLength(mus.getOptimalFiberLength())
        m.setTendonSlackLength(mus.getTendonSlackLength())
        m.setPennationAngleAtOptimalFiberLength(mus.getPennationAngleAtOptimalFiberLength())
        m.setMaxContractionVelocity(mus.getMaxContractionVelocity())
        if muscle_class != "DeGrooteFregly2016Muscle":  # it refuses any optimal_force but 1
            m.setOptimalForce(mus.getOptimalForce())
        m.setMinControl(mus.getMinControl())
        m.setMaxControl(mus.getMaxControl())
        m.set_path(mus.get_path())  # copies the path property (points, conditional points)
        new.append(m)
    _remove_muscles(model)
    for m in new:
        model.addForce(m)


def _remove_muscles(model: Any) -> None:
    fs = model.updForceSet()
    for name in [m.getName() for m in _muscles(model)]:
        fs.remove(fs.getIndex(name))


def _variant_name(path: Path, muscle_class: str | None, remove_muscles: bool,
                  gravity: tuple[float, float, float] | None) -> str:
    parts = [path.stem]
    if muscle_class is not None:
        parts.append(muscle_class)
    if remove_muscles:
        parts.append("no_muscles")
    if gravity is not None:
        parts.append("gravity_" + "_".join(f"{g:g}" for g in gravity))
    return "__".join(parts) + ".osim"


def write_muscle_variant(model_path: str | Path, muscle_class: str,
                         out_path: str | Path) -> Path:
    """Write ``model_path`` with every muscle replaced by a ``muscle_class`` on the same path.

    Parameters
    ----------
    model_path
        The ``.osim`` file to start from.
    muscle_class
        One of :data:`MUSCLE_CLASSES`.
    out_path
        The ``.osim`` file to write (OpenSim's ``printToXML``); its folder must exist.

    Returns
    -------
    Path
        ``out_path``.

    See :func:`_replace_muscles` for what is copied; the rest are OpenSim's defaults
    for the class (e.g. Millard2012's fiber_damping 0.1, DeGroote-Fregly's explicit
    tendon dynamics with the normalised tendon force as state).
    """
    osim = _osim()
    model_path, out_path = Path(model_path), Path(out_path)
    if not model_path.is_file():
        raise CarpusError(f"write_muscle_variant: no model file {model_path}")
    _check_class("write_muscle_variant", muscle_class)
    with _quiet(osim):
        model = osim.Model(str(model_path))
        _replace_muscles(osim, model, muscle_class)
        model.finalizeConnections()
        model.printToXML(str(out_path))
    return out_path


def free_coordinates(model: Any, state: Any) -> list[Any]:
    """OpenSim coordinates that are neither locked nor coupled, in CoordinateSet order."""
    cs = model.getCoordinateSet()
    coords = [cs.get(i) for i in range(cs.getSize())]
    return [c for c in coords if not c.getLocked(state) and not c.isDependent(state)]


def _couplers(osim: Any, model: Any) -> list[Any]:
    cons = model.getConstraintSet()
    out = []
    for i in range(cons.getSize()):
        c = osim.CoordinateCouplerConstraint.safeDownCast(cons.get(i))
        if c is not None and c.get_isEnforced():
            out.append(c)
    return out


def _set_coupled(osim: Any, model: Any, state: Any) -> None:
    """Set each coupled coordinate and speed from its coupler: q_d = s f(q_i), u_d = s f' u_i."""
    cs = model.getCoordinateSet()
    for _ in range(2):  # a coupler may depend on another coupler's dependent coordinate
        for con in _couplers(osim, model):
            names = con.getIndependentCoordinateNames()
            indep = [cs.get(names.get(j)) for j in range(names.getSize())]
            x = osim.Vector([c.getValue(state) for c in indep])
            f = con.getFunction()
            prop = con.getPropertyByName("scale_factor")
            scale = float(osim.PropertyHelper.getValueDouble(prop))
            speed = 0.0
            for j, c in enumerate(indep):
                # a plain list, not opensim's StdVectorInt proxy: once ezc3d (another SWIG
                # module, used by the C3D reader) has run, SWIG refuses that proxy here
                slope = f.calcDerivative([j], x)
                speed += scale * slope * c.getSpeedValue(state)
            dep = cs.get(con.getDependentCoordinateName())
            dep.setValue(state, scale * f.calcValue(x), False)
            dep.setSpeedValue(state, speed)


def _integrator_method(osim: Any, integrator: str) -> Any:
    attr = f"IntegratorMethod_{integrator}"
    if integrator not in INTEGRATORS or not hasattr(osim.Manager, attr):
        available = [n for n in INTEGRATORS if hasattr(osim.Manager, f"IntegratorMethod_{n}")]
        raise unknown("integrator", integrator, available)
    return getattr(osim.Manager, attr)


def _write_variant(osim: Any, model_path: Path, workdir: Path | None, muscle_class: str | None,
                   remove_muscles: bool, gravity: tuple[float, float, float] | None) -> Path:
    folder = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="osim_fwd_"))
    folder.mkdir(parents=True, exist_ok=True)
    variant = osim.Model(str(model_path))
    if muscle_class is not None:
        _replace_muscles(osim, variant, muscle_class)
    if remove_muscles:
        _remove_muscles(variant)
    if gravity is not None:
        variant.set_gravity(osim.Vec3(*gravity))
    variant.finalizeConnections()
    out = folder / _variant_name(model_path, muscle_class, remove_muscles, gravity)
    variant.printToXML(str(out))
    return out


def _initial_state(osim: Any, model: Any, state: Any, q0: dict[str, float],
                   qdot0: dict[str, float], activations: list[float]) -> list[Any]:
    """Set the free coordinates, the coupled ones, the activations; equilibrate the muscles."""
    free = free_coordinates(model, state)
    free_names = [c.getName() for c in free]
    for key in (*q0, *qdot0):
        if key not in free_names:
            raise unknown("free coordinate", key, free_names)
    for c in free:
        if c.getName() in q0:
            c.setValue(state, math.radians(q0[c.getName()]), False)
        if c.getName() in qdot0:
            c.setSpeedValue(state, math.radians(qdot0[c.getName()]))
    _set_coupled(osim, model, state)
    muscles = _muscles(model)
    for mus, a in zip(muscles, activations, strict=True):
        mus.setActivation(state, a)
    if muscles:
        model.equilibrateMuscles(state)
    state.setTime(0.0)
    return free


def _states_at_steps(osim: Any, model: Any, manager: Any, state: Any,
                     names: list[str]) -> tuple[_FloatArray, _FloatArray, _FloatArray]:
    """The Manager's recorded states (n_rec, n_y) and OpenSim's derivatives of them."""
    table = manager.getStatesTable()
    labels = list(table.getColumnLabels())
    if sorted(labels) != sorted(names):
        raise CarpusError("opensim_forward: the states table's columns are not the model's states")
    times = np.array(table.getIndependentColumn(), dtype=np.float64)
    y = table.getMatrix().to_numpy().astype(np.float64)[:, [labels.index(n) for n in names]]
    keep = np.concatenate(([True], np.diff(times) > 0.0))  # a state recorded twice
    times, y = times[keep], y[keep]
    work = osim.State(state)
    ydot = np.empty_like(y)
    for k in range(len(times)):
        work.setTime(float(times[k]))
        model.setStateVariableValues(work, osim.Vector(y[k].tolist()))
        model.realizeAcceleration(work)
        ydot[k] = [model.getStateVariableDerivativeValue(work, n) for n in names]
    return times, y, ydot


def _state_column(names: list[str], path: str) -> int:
    return names.index(path) if path in names else -1


# --------------------------------------------------------------------------- the run


def opensim_forward(
    model_path: str | Path,
    *,
    excitations: Mapping[str, float],
    default_excitation: float = 0.01,
    duration: float = 1.0,
    accuracy: float = 1e-8,
    muscle_class: str | None = None,
    q0_deg: Mapping[str, float] | None = None,
    qdot0_deg: Mapping[str, float] | None = None,
    remove_muscles: bool = False,
    gravity: tuple[float, float, float] | None = None,
    report_interval: float = 0.001,
    integrator: str = "RungeKuttaMerson",
    workdir: Path | None = None,
) -> OpenSimRun:
    """Run OpenSim 4.6's Manager on ``model_path`` under constant excitations.

    Parameters
    ----------
    model_path
        The ``.osim`` file (e.g. ``wrist_hand_wrist6.osim``).
    excitations
        Muscle name -> constant excitation (dimensionless); muscles not named get
        ``default_excitation``. Not clamped (OpenSim 4.6 does not clamp either).
        Must be empty with ``remove_muscles``.
    default_excitation
        Excitation of the muscles not in ``excitations``.
    duration : s
        Simulated time, from t = 0.
    accuracy
        The integrator's relative accuracy (``Manager.setIntegratorAccuracy``).
    muscle_class
        None: the file's own muscles. Else one of :data:`MUSCLE_CLASSES`: every muscle
        is replaced by one of that class on the same path (see
        :func:`write_muscle_variant`) and the written file is run.
    q0_deg, qdot0_deg : deg, deg/s
        Initial values of free coordinates (others: default pose, speed 0).
    remove_muscles
        Run with no muscles at all (a pure multibody run; the file written is run).
    gravity : (3,) m/s^2
        Replace the model's gravity (the file written is run).
    report_interval : s
        Step of the output grid; ``duration`` must be a whole number of them.
    integrator
        One of :data:`INTEGRATORS` (``Manager.IntegratorMethod``).
    workdir
        Folder for written model files (a new temporary folder by default).

    Returns
    -------
    OpenSimRun

    Raises
    ------
    CarpusError
        Bad argument, unknown muscle or coordinate name (``UnknownNameError``), or
        OpenSim's integration stopped before ``duration``.
    """
    osim = _osim()
    model_path = Path(model_path)
    if not model_path.is_file():
        raise CarpusError(f"opensim_forward: no model file {model_path}")
    duration = _positive("duration", duration)
    accuracy = _positive("accuracy", accuracy)
    report_interval = _positive("report_interval", report_interval)
    n_report = round(duration / report_interval)
    if n_report < 1 or abs(n_report * report_interval - duration) > 1e-9 * duration:
        raise CarpusError(f"opensim_forward: duration {duration!r} s is not a whole number of "
                          f"report_interval {report_interval!r} s")
    exc = _finite_map("excitations", excitations)
    default = _finite_map("default_excitation", {"": default_excitation})[""]
    q0, qdot0 = _finite_map("q0_deg", q0_deg), _finite_map("qdot0_deg", qdot0_deg)
    _check_class("opensim_forward", muscle_class)
    if remove_muscles and (exc or muscle_class is not None):
        raise CarpusError("opensim_forward: remove_muscles=True takes no excitations "
                          "and no muscle_class")
    g: tuple[float, float, float] | None = None
    if gravity is not None:
        g3 = tuple(float(v) for v in gravity)
        if len(g3) != 3 or not all(math.isfinite(v) for v in g3):
            raise CarpusError(f"opensim_forward: gravity must be 3 finite numbers, got {gravity!r}")
        g = (g3[0], g3[1], g3[2])
    method = _integrator_method(osim, integrator)

    with _quiet(osim):
        run_path = model_path
        if muscle_class is not None or remove_muscles or g is not None:
            run_path = _write_variant(osim, model_path, workdir, muscle_class, remove_muscles, g)

        t_setup = time.perf_counter()
        model = osim.Model(str(run_path))
        names = [m.getName() for m in _muscles(model)]
        for key in exc:
            if key not in names:
                raise unknown("muscle", key, names)
        values = [exc.get(n, default) for n in names]
        if names:
            ctrl = osim.PrescribedController()
            ctrl.setName("constant_excitations")
            for mus, v in zip(_muscles(model), values, strict=True):
                ctrl.addActuator(mus)
                ctrl.prescribeControlForActuator(mus.getName(), osim.Constant(v))
            model.addController(ctrl)
        state = model.initSystem()
        free = _initial_state(osim, model, state, q0, qdot0, values)
        muscles = _muscles(model)
        model.realizeVelocity(state)
        excitation = [m.getExcitation(state) for m in muscles]
        manager = osim.Manager(model)
        manager.setIntegratorMethod(method)  # makes a new integrator: the accuracy after it
        manager.setIntegratorAccuracy(accuracy)
        manager.initialize(state)
        setup_time = time.perf_counter() - t_setup

        c0, w0 = time.process_time(), time.perf_counter()
        final = manager.integrate(duration)
        wall = time.perf_counter() - w0
        cpu = time.process_time() - c0
        if abs(final.getTime() - duration) > 1e-12 * max(1.0, duration):
            raise CarpusError(f"opensim_forward: OpenSim's {integrator} stopped at "
                              f"t = {final.getTime():.6g} s of {duration:g} s ({run_path})")

        sv = model.getStateVariableNames()
        sv_names = [sv.get(i) for i in range(sv.getSize())]
        step_t, y, ydot = _states_at_steps(osim, model, manager, state, sv_names)
        t_grid = np.arange(n_report + 1) * report_interval
        t_grid[-1] = duration
        y_grid = CubicHermiteSpline(step_t, y, ydot, axis=0)(t_grid)

        n_t, n_mus = len(t_grid), len(muscles)
        activation, force = np.empty((n_t, n_mus)), np.empty((n_t, n_mus))
        fiber = np.full((n_t, n_mus), np.nan)
        kinetic, potential = np.empty(n_t), np.full(n_t, np.nan)
        a_col = [_state_column(sv_names, f"{m.getAbsolutePathString()}/activation")
                 for m in muscles]
        l_col = [_state_column(sv_names, f"{m.getAbsolutePathString()}/fiber_length")
                 for m in muscles]
        has_potential = True
        work = osim.State(state)
        for k, tk in enumerate(t_grid):
            work.setTime(float(tk))
            model.setStateVariableValues(work, osim.Vector(y_grid[k].tolist()))
            model.realizeDynamics(work)
            kinetic[k] = model.calcKineticEnergy(work)
            if has_potential:
                try:
                    potential[k] = model.calcPotentialEnergy(work)
                except RuntimeError:  # Schutte1993Muscle_Deprecated: "NOT IMPLEMENTED"
                    has_potential = False
                    potential[:] = np.nan
            for i, mus in enumerate(muscles):
                activation[k, i] = (y_grid[k, a_col[i]] if a_col[i] >= 0
                                    else mus.getActivation(work))
                if l_col[i] >= 0:
                    fiber[k, i] = y_grid[k, l_col[i]]
                force[k, i] = mus.getTendonForce(work)
        q = np.rad2deg(y_grid[:, [sv_names.index(f"{c.getAbsolutePathString()}/value")
                                  for c in free]])
        qdot = np.rad2deg(y_grid[:, [sv_names.index(f"{c.getAbsolutePathString()}/speed")
                                     for c in free]])
        classes = tuple(m.getConcreteClassName() for m in muscles)
        free_names = tuple(c.getName() for c in free)

    for name, arr in (("q", q), ("qdot", qdot), ("tendon_force", force),
                      ("activation", activation), ("kinetic_energy", kinetic)):
        if not np.all(np.isfinite(arr)):
            raise CarpusError(f"opensim_forward: OpenSim's {name} is not finite ({run_path})")
    return OpenSimRun(
        t=_ro(t_grid), q=_ro(q), qdot=_ro(qdot), coordinate_names=free_names,
        muscle_names=tuple(names), muscle_class=classes, excitation=_ro(excitation),
        activation=_ro(activation), fiber_length=_ro(fiber), tendon_force=_ro(force),
        kinetic_energy=_ro(kinetic), potential_energy=_ro(potential), step_times=_ro(step_t),
        wall_time_s=wall, cpu_time_s=cpu, setup_time_s=setup_time, n_steps=len(step_t) - 1,
        model_file=run_path, integrator=integrator, accuracy=accuracy, duration=duration)
