"""Synthetic HD-EMG with ground truth: motor-unit pools → MUAPs over grids → noise.

Per group (one grid each, e.g. ``CST_FLE`` over the flexors and ``CST_EXT`` over the
extensors):

1. an excitation profile e(t) ∈ [0, 1] drives a pool of ``n_units`` motor units with
   the Fuglevand-type recruitment and rate coding of
   :func:`carpus.emg.synthetic.motor_unit_discharges` (thresholds
   ``0.02 + 0.5 (j/n)^1.5``, 8 → 35 Hz, ISI CV 0.15; Fuglevand et al. 1993);
2. each unit has an innervation zone (IZ) position, a lateral position, a depth, a
   conduction velocity and fibre semi-lengths; its monopolar MUAP on electrode
   (x, y) is the sum of two second-order Hermite–Rodriguez waves
   (Lo Conte et al. 1994) travelling from the IZ towards both tendons,
   ``ψ(τ) = (1 − 2 τ²/λ²) exp(−τ²/λ²)`` delayed by ``|x − x_IZ| / v``, extinguished
   beyond the fibre end, plus a non-propagating end-of-fibre component
   (first-order HR at ``L / v``);
3. volume conduction: amplitude ``A_j / (1 + (ρ/ρ₀)²)`` and width
   ``λ = λ₀ (1 + ρ/ρ₁)`` with ``ρ = √(depth² + Δy²)`` the distance from the
   fibre axis to the electrode, so deep and lateral units are small and wide;
   unit size ``A_j`` grows exponentially with the recruitment rank (Fuglevand's
   size principle, 10-fold range);
4. white Gaussian noise per grid at ``snr_db`` = 10 log10(mean signal power / noise
   power).

Departures from the published models
------------------------------------
The volume conductor is a phenomenological decay law, not the layered cylinder
of Farina & Merletti (2001); fibres are parallel to the grid rows; MUAP shapes do
not change over time; noise is white. All geometry ranges are [DEFAULT]s,
configurable in :class:`GeneratorSettings`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import oaconvolve

from carpus.emg.neural import MotorUnitDischarges
from carpus.emg.synthetic import motor_unit_discharges
from carpus.errors import CarpusError

from carpus.emg.hdemg.layout import GridLayout, HDEMGRecording, grid_layout

__all__ = ["GeneratorSettings", "MotorUnitGeometry", "SyntheticHDEMG", "default_excitation",
           "generate", "muaps_for_pool"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True, kw_only=True)
class GeneratorSettings:
    """Settings of the synthetic HD-EMG generator (all [DEFAULT]s).

    Attributes
    ----------
    duration : s.  sample_rate : Hz (2048, the paper's).  snr_db : dB per grid.
    groups : one grid per group, named like the CST groups of :mod:`carpus.emg`.
    layout : grid layout name (``GR08MM1305``: 13×5, 8 mm, 64 channels).
    n_units : motor units per pool.
    level : plateau excitation of the default profile (0..1).
    depth : (min, max) m, depth of the unit's fibre axis under the skin.
    lateral_margin : m, units lie up to this far beyond the grid's side columns.
    iz_spread : m, SD of the IZ position about the grid's middle row.
    semi_length : (min, max) m, IZ-to-tendon fibre length on each side.
    velocity : (min, max) m/s, conduction velocity.
    width : s, λ₀ of the Hermite–Rodriguez wave directly over the fibre.
    rho0, rho1 : m, amplitude and width decay distances.
    muap_window : (before, after) s around the discharge.
    amplitude : V, MUAP peak scale of the smallest unit.
    seed : random seed.
    """

    duration: float = 30.0
    sample_rate: float = 2048.0
    snr_db: float = 20.0
    groups: tuple[str, ...] = ("CST_FLE", "CST_EXT")
    layout: str = "GR08MM1305"
    n_units: int = 30
    level: float = 0.3
    depth: tuple[float, float] = (3e-3, 14e-3)
    lateral_margin: float = 8e-3
    iz_spread: float = 8e-3
    semi_length: tuple[float, float] = (35e-3, 60e-3)
    velocity: tuple[float, float] = (3.5, 5.0)
    width: float = 1.0e-3
    rho0: float = 6e-3
    rho1: float = 8e-3
    muap_window: tuple[float, float] = (0.008, 0.032)
    amplitude: float = 20e-6
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("duration", "sample_rate", "width", "rho0", "rho1", "amplitude"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise CarpusError(f"GeneratorSettings.{name} must be > 0; got {v!r}")
        if not math.isfinite(self.snr_db):
            raise CarpusError(f"GeneratorSettings.snr_db must be finite; got {self.snr_db!r}")
        if int(self.n_units) != self.n_units or self.n_units < 1:
            raise CarpusError(f"GeneratorSettings.n_units must be a positive integer")
        if not self.groups or len(set(self.groups)) != len(self.groups):
            raise CarpusError(f"GeneratorSettings.groups must be distinct names; got {self.groups}")
        if not 0 < self.level <= 1:
            raise CarpusError(f"GeneratorSettings.level must lie in (0, 1]; got {self.level}")
        grid_layout(self.layout)


@dataclass(frozen=True, slots=True, kw_only=True)
class MotorUnitGeometry:
    """Per-unit anatomy of one pool, arrays of shape (n_units,), SI units."""

    size: FloatArray
    iz: FloatArray
    lateral: FloatArray
    depth: FloatArray
    velocity: FloatArray
    semi_length_minus: FloatArray
    semi_length_plus: FloatArray

    def to_dict(self) -> dict:
        """JSON-ready columns."""
        return {k: np.asarray(getattr(self, k)).tolist() for k in self.__slots__}


@dataclass(frozen=True, slots=True, kw_only=True)
class SyntheticHDEMG:
    """A generated recording with its ground truth.

    Attributes
    ----------
    recording : the signals (one grid per group).
    discharges : true discharge times per group (sample instants, s).
    muaps : group → (n_units, n_window, n_channels) V, noise-free MUAPs; sample
        ``i`` of the window is at ``(i − pre) / fs`` after the discharge.
    pre : samples of the window before the discharge.
    excitation : (n_samples, n_groups) the driving profiles.
    geometry : group → :class:`MotorUnitGeometry`.
    noise_sd : group → V, SD of the added noise.
    settings : the settings used.
    """

    recording: HDEMGRecording
    discharges: MotorUnitDischarges
    muaps: Mapping[str, FloatArray]
    pre: int
    excitation: FloatArray
    geometry: Mapping[str, MotorUnitGeometry]
    noise_sd: Mapping[str, float]
    settings: GeneratorSettings = field(default_factory=GeneratorSettings)

    def active_units(self, group: str, min_discharges: int = 10) -> tuple[int, ...]:
        """Indices of the units of ``group`` with at least ``min_discharges`` discharges."""
        return tuple(j for j, t in enumerate(self.discharges.units[group])
                     if t.size >= min_discharges)


def default_excitation(n_samples: int, sample_rate: float, level: float, *,
                       ramp: float = 1.0, modulation: float = 0.3, frequency: float = 0.4,
                       phase: float = 0.0) -> FloatArray:
    """Trapezoid (``ramp`` s up and down) at ``level``, modulated ±``modulation``·level.

    Returns (n_samples,) excitation in [0, 1]; the sinusoidal modulation at
    ``frequency`` Hz makes the CST vary within the 2 Hz band (a flat plateau would
    make CST correlations trivial).
    """
    t = np.arange(n_samples) / sample_rate
    dur = n_samples / sample_rate
    ramp = min(ramp, dur / 3)
    env = np.clip(np.minimum(t / ramp, (dur - t) / ramp), 0.0, 1.0)
    mod = 1.0 + modulation * np.sin(2 * np.pi * frequency * t + phase)
    return np.clip(level * env * mod, 0.0, 1.0)


def _geometry(n: int, layout: GridLayout, s: GeneratorSettings, rng: np.random.Generator
              ) -> MotorUnitGeometry:
    width = (layout.n_cols - 1) * layout.ied
    length = (layout.n_rows - 1) * layout.ied
    return MotorUnitGeometry(
        size=np.exp(np.log(10.0) * np.arange(n) / max(n - 1, 1)),
        iz=length / 2 + s.iz_spread * rng.standard_normal(n),
        lateral=rng.uniform(-s.lateral_margin, width + s.lateral_margin, n),
        depth=rng.uniform(*s.depth, n),
        velocity=rng.uniform(*s.velocity, n),
        semi_length_minus=rng.uniform(*s.semi_length, n),
        semi_length_plus=rng.uniform(*s.semi_length, n),
    )


def _hr2(tau: FloatArray, lam: FloatArray) -> FloatArray:
    u = np.clip(tau / lam, -30.0, 30.0)
    return (1.0 - 2.0 * u * u) * np.exp(-u * u)


def _hr1(tau: FloatArray, lam: FloatArray) -> FloatArray:
    u = np.clip(tau / lam, -30.0, 30.0)
    return 2.3316 * u * np.exp(-u * u)  # peak 1 at u = 1/√2


def muaps_for_pool(geometry: MotorUnitGeometry, layout: GridLayout, sample_rate: float,
                   settings: GeneratorSettings) -> tuple[FloatArray, int]:
    """Noise-free monopolar MUAPs, (n_units, n_window, n_channels) V, and ``pre`` (samples).

    See the module docstring for the model (two propagating second-order
    Hermite–Rodriguez waves with fibre-end extinction and an end-of-fibre wave,
    amplitude ``∝ 1/(1 + (ρ/ρ₀)²)``, width ``∝ 1 + ρ/ρ₁``).
    """
    fs = float(sample_rate)
    pre = int(round(settings.muap_window[0] * fs))
    post = int(round(settings.muap_window[1] * fs))
    t = (np.arange(-pre, post) / fs)[None, :, None]            # (1, L, 1)
    pos = layout.positions()                                   # (C, 2)
    g = geometry
    x = pos[None, None, :, 0]
    y = pos[None, None, :, 1]
    col = (lambda a: np.asarray(a)[:, None, None])
    rho = np.sqrt(col(g.depth) ** 2 + (y - col(g.lateral)) ** 2)
    amp = settings.amplitude * col(g.size) / (1.0 + (rho / settings.rho0) ** 2)
    lam = settings.width * (1.0 + rho / settings.rho1)
    out = np.zeros((g.size.size, t.shape[1], pos.shape[0]))
    edge = 3e-3  # m, width of the fibre-end extinction
    for sign, semi in ((1.0, g.semi_length_plus), (-1.0, g.semi_length_minus)):
        d = sign * (x - col(g.iz))                             # distance along the wave's path
        on_side = 1.0 / (1.0 + np.exp(np.clip(-d / 2e-3, -50, 50)))
        alive = 1.0 / (1.0 + np.exp(np.clip((d - col(semi)) / edge, -50, 50)))
        delay = np.abs(d) / col(g.velocity)
        out += 0.5 * amp * on_side * alive * _hr2(t - delay, lam)
        # end-of-fibre (non-propagating) component, seen by all electrodes
        end_x = col(g.iz) + sign * col(semi)
        r_end = np.sqrt(rho ** 2 + (x - end_x) ** 2)
        t_end = col(semi) / col(g.velocity)
        out += -0.25 * settings.amplitude * col(g.size) / (1.0 + (r_end / settings.rho0) ** 2) \
            * _hr1(t - t_end, settings.width * (1.0 + r_end / settings.rho1))
    return out, pre


def generate(settings: GeneratorSettings | None = None,
             excitation: ArrayLike | None = None) -> SyntheticHDEMG:
    """Generate a synthetic HD-EMG recording with its ground truth (deterministic per seed).

    Parameters
    ----------
    settings : :class:`GeneratorSettings`.
    excitation : optional (n_samples, n_groups) profile in [0, 1]; default
        :func:`default_excitation` at ``settings.level`` (phase-shifted per group).

    Returns
    -------
    SyntheticHDEMG
    """
    s = settings or GeneratorSettings()
    fs = s.sample_rate
    n = int(round(s.duration * fs))
    layout = grid_layout(s.layout)
    if excitation is None:
        exc = np.stack([default_excitation(n, fs, s.level, phase=np.pi * k)
                        for k in range(len(s.groups))], axis=1)
    else:
        exc = np.asarray(excitation, dtype=np.float64)
        if exc.ndim == 1:
            exc = exc[:, None]
        if exc.shape != (n, len(s.groups)):
            raise CarpusError(f"excitation must have shape ({n}, {len(s.groups)}); got {exc.shape}")
        if not np.all(np.isfinite(exc)) or exc.min() < 0 or exc.max() > 1:
            raise CarpusError("excitation must be finite and lie in [0, 1]")
    rng = np.random.default_rng(s.seed)
    units: dict[str, tuple[FloatArray, ...]] = {}
    muaps: dict[str, FloatArray] = {}
    geometry: dict[str, MotorUnitGeometry] = {}
    noise_sd: dict[str, float] = {}
    blocks = []
    pre = 0
    for k, group in enumerate(s.groups):
        trains = motor_unit_discharges(exc[:, k], fs, s.n_units, rng)
        geo = _geometry(s.n_units, layout, s, rng)
        h, pre = muaps_for_pool(geo, layout, fs, s)
        sig = np.zeros((n + h.shape[1], layout.n_channels))
        for j, times in enumerate(trains):
            if times.size == 0:
                continue
            train = np.zeros(n)
            train[np.round(times * fs).astype(np.int64)] = 1.0
            sig[: n + h.shape[1] - 1] += oaconvolve(train[:, None], h[j], axes=0)
        sig = sig[pre: pre + n]
        power = float(np.mean(sig ** 2))
        sd = math.sqrt(power / 10 ** (s.snr_db / 10)) if power > 0 else s.amplitude * 0.1
        blocks.append(sig + sd * rng.standard_normal(sig.shape))
        units[group] = trains
        muaps[group] = h
        geometry[group] = geo
        noise_sd[group] = sd
    rec = HDEMGRecording(data=np.concatenate(blocks, axis=1), sample_rate=fs, grids=s.groups,
                         layouts=(layout,) * len(s.groups),
                         meta={"source": "carpus.emg.hdemg.generate", "snr_db": s.snr_db,
                               "seed": s.seed})
    return SyntheticHDEMG(recording=rec, discharges=MotorUnitDischarges(units=units), muaps=muaps,
                          pre=pre, excitation=exc, geometry=geometry, noise_sd=noise_sd,
                          settings=s)
