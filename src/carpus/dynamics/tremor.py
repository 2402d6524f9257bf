"""Tremor analysis of joint-angle trajectories (Yao 2012, Sec. III-IV; spec 4.1).

Per DoF: the dominant frequency of the angle (Welch PSD), the amplitude of the
band-passed angle (RMS and peak-to-peak) and the RMS angular acceleration, also
expressed in g as the tangential acceleration of a hand point at ``hand_point``
metres from the joint (what an accelerometer on the hand would read, ignoring the
centripetal part), to compare with the accelerometer data of Yao's Fig. 7.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from carpus._deprecated import renamed
from carpus.errors import CarpusError

__all__ = ["TremorMetrics", "TremorResult", "tremor_metrics"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True, kw_only=True)
class TremorResult:
    """An FES tremor run (:func:`carpus.models.yao2012.simulate_yao2012`), one run or a batch.

    ``...`` is ``()`` for one run and ``(N,)`` for a batch.

    Attributes
    ----------
    time : (n_t,) s
    coordinate_names : tuple of str, the ``n_dof`` coordinates (Yao: flexion, deviation,
        pro_sup)
    muscle_names : tuple of str, ``n_mus`` names
    angles, velocities, accelerations : (..., n_t, n_dof) rad, rad/s, rad/s^2
    activations : (..., n_t, n_mus) calcium activation ``a`` (unit-free)
    fatigue : (..., n_t, n_mus) fitness ``p`` in ``[p_min, 1]``
    pulse_width : (..., n_t, n_mus) s, the stimulation at ``time``
    forces : (..., n_t, n_mus) N, muscle (tendon) forces
    active_moments : (..., n_t, n_dof) N m, ``R(q) F``
    passive_moments : (..., n_t, n_dof) N m, elastic + damping (+ extra linear stiffness)
    gravity_moments : (..., n_t, n_dof) N m, the hand's weight (Yao: ``m g d cos th_RUD``)
    n_steps, n_rejected, n_rhs : (...,) int, accepted steps, rejected steps and
        right-hand-side evaluations.
    status : (...,) int, 0 for a member that reached the end; otherwise the integrator's
        status (see :data:`carpus.dynamics.integrators.STATUS_MESSAGES`) or -1 for an
        angle beyond the run's ``max_angle``; its rows after ``t_reached`` are NaN.
    message : tuple of str per member: "ok" or what went wrong.
    t_reached : (...,) s, the last time each member reached.
    """

    time: FloatArray
    coordinate_names: tuple[str, ...]
    muscle_names: tuple[str, ...]
    angles: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    activations: FloatArray
    fatigue: FloatArray
    pulse_width: FloatArray
    forces: FloatArray
    active_moments: FloatArray
    passive_moments: FloatArray
    gravity_moments: FloatArray
    n_steps: IntArray
    n_rejected: IntArray
    n_rhs: IntArray
    status: IntArray
    message: tuple[str, ...]
    t_reached: FloatArray

    @property
    def batch_size(self) -> int | None:
        """``N`` for a batch, None for a single run."""
        return None if self.angles.ndim == 2 else int(self.angles.shape[0])

    @property
    def ok(self) -> bool:
        """True when every member reached the end of the run."""
        return bool(np.all(np.asarray(self.status) == 0))

    def member(self, i: int) -> TremorResult:
        """Member ``i`` of a batch as a single-run trajectory."""
        if self.batch_size is None:
            raise CarpusError("member(): this trajectory is a single run, not a batch")
        if not -self.batch_size <= i < self.batch_size:
            raise CarpusError(f"member(): index {i} out of range for a batch of {self.batch_size}")
        kw = {f: getattr(self, f)[i] for f in TRAJECTORY_BATCHED}
        return TremorResult(time=self.time, coordinate_names=self.coordinate_names,
                            muscle_names=self.muscle_names, message=(self.message[i],), **kw)


TRAJECTORY_BATCHED = ("angles", "velocities", "accelerations", "activations", "fatigue",
                      "pulse_width", "forces", "active_moments", "passive_moments",
                      "gravity_moments", "n_steps", "n_rejected", "n_rhs", "status", "t_reached")


@dataclass(frozen=True, slots=True, kw_only=True)
class TremorMetrics:
    """Tremor measures per DoF; arrays ``(..., n_dof)``, SI units and radians.

    Attributes
    ----------
    coordinate_names : tuple of str
    dominant_frequency : Hz, peak of the Welch PSD inside ``band``.
    rms : rad, RMS of the band-passed angle.
    peak_to_peak : rad, max - min of the band-passed angle.
        Both over ``start <= t <= t_end - 1/band[0]`` (the end is dropped: filter
        end effects).
    rms_acceleration : rad/s^2, RMS of the angular acceleration (not filtered).
    rms_acceleration_g : g, ``hand_point * rms_acceleration / g``.
    band : (low, high) Hz; start : s, analysed from this time on; hand_point : m.
    """

    coordinate_names: tuple[str, ...]
    dominant_frequency: FloatArray
    rms: FloatArray
    peak_to_peak: FloatArray
    rms_acceleration: FloatArray
    rms_acceleration_g: FloatArray
    band: tuple[float, float]
    start: float
    hand_point: float

    def summary(self) -> dict[str, dict[str, float]]:
        """Per DoF: dominant_frequency_hz, rms_deg, peak_to_peak_deg, rms_acc_deg_s2,
        rms_acc_g (single runs only)."""
        if self.rms.ndim != 1:
            raise CarpusError("summary(): only for a single run, not a batch")
        out = {}
        for j, name in enumerate(self.coordinate_names):
            out[name] = {
                "dominant_frequency_hz": float(self.dominant_frequency[j]),
                "rms_deg": float(np.rad2deg(self.rms[j])),
                "peak_to_peak_deg": float(np.rad2deg(self.peak_to_peak[j])),
                "rms_acc_deg_s2": float(np.rad2deg(self.rms_acceleration[j])),
                "rms_acc_g": float(self.rms_acceleration_g[j]),
            }
        return out


def tremor_metrics(
    trajectory: Any,
    *,
    band: tuple[float, float] = (2.0, 15.0),
    start: float = 0.5,
    hand_point: float = 0.086,
    gravity: float = 9.81,
    segment: float = 4.0,
    resolution: float = 0.01,
) -> TremorMetrics:
    """Tremor measures of a :class:`TremorResult`.

    Parameters
    ----------
    trajectory : TremorResult
        Uniformly sampled (``time`` evenly spaced), single run or batch.
    band : (low, high) Hz
        Band-pass (4th-order Butterworth, zero phase) for the amplitudes and the
        search range of the dominant frequency. [DEFAULT 2-15 Hz: physiological and
        FES-driven tremor; removes the gravity sag and slow drift.]
    start : s
        Analyse from this time on (drop the initial transient) [DEFAULT 0.5 s].
    hand_point : m
        Distance from the joint of the point whose acceleration is given in g
        [DEFAULT 0.086 m, Yao's d].
    gravity : m/s^2
        The g of the conversion.
    segment : s
        Welch segment length (Hann window, 50 % overlap), shortened to the record.
    resolution : Hz
        Frequency grid of the PSD (zero padding), so that the peak is located
        to about ``resolution`` rather than to ``1/segment``.

    Returns
    -------
    TremorMetrics
    """
    t = np.asarray(trajectory.time, dtype=np.float64)
    if t.size < 16:
        raise CarpusError("tremor_metrics: need at least 16 samples")
    dt = np.diff(t)
    if np.any(np.abs(dt - dt[0]) > 1e-9 * max(1.0, abs(t[-1]))):
        raise CarpusError("tremor_metrics: the time grid must be uniform")
    fs = 1.0 / float(dt[0])
    lo, hi = (float(b) for b in band)
    if not 0 < lo < hi < fs / 2:
        raise CarpusError(f"tremor_metrics: band must satisfy 0 < low < high < {fs / 2:g} Hz; "
                          f"got {band!r}")
    keep = t >= t[0] + start
    if keep.sum() < 16:
        raise CarpusError(f"tremor_metrics: fewer than 16 samples after start = {start} s")
    ang = np.moveaxis(np.asarray(trajectory.angles)[..., keep, :], -2, -1)  # (..., dof, n)
    acc = np.moveaxis(np.asarray(trajectory.accelerations)[..., keep, :], -2, -1)
    n = ang.shape[-1]
    sos = signal.butter(4, [lo, hi], btype="bandpass", fs=fs, output="sos")
    # Filter the whole record (detrended), then measure amplitudes away from both ends:
    # from ``start`` on, and not in the last 1/low seconds, where the zero-phase
    # filter's end effects would inflate the peak-to-peak amplitude.
    whole = np.moveaxis(np.asarray(trajectory.angles), -2, -1)
    padlen = min(whole.shape[-1] - 1, 3 * (2 * sos.shape[0] + 1))
    filt_all = signal.sosfiltfilt(sos, signal.detrend(whole, axis=-1), axis=-1, padlen=padlen)
    inner = keep & (t <= t[-1] - 1.0 / lo)
    if inner.sum() < 16:
        inner = keep
    filt = filt_all[..., inner]
    rms = np.sqrt(np.mean(filt**2, axis=-1))
    p2p = filt.max(axis=-1) - filt.min(axis=-1)
    nper = min(n, int(round(segment * fs)))
    nfft = max(nper, int(2 ** np.ceil(np.log2(fs / resolution))))
    freqs, psd = signal.welch(ang, fs=fs, nperseg=nper, nfft=nfft, detrend="linear", axis=-1)
    inband = (freqs >= lo) & (freqs <= hi)
    idx = np.argmax(psd[..., inband], axis=-1)
    dom = freqs[inband][idx]
    flat = np.max(psd[..., inband], axis=-1) <= 0.0
    dom = np.where(flat, np.nan, dom)
    rms_acc = np.sqrt(np.mean(acc**2, axis=-1))
    return TremorMetrics(
        coordinate_names=tuple(trajectory.coordinate_names),
        dominant_frequency=dom, rms=rms, peak_to_peak=p2p, rms_acceleration=rms_acc,
        rms_acceleration_g=hand_point * rms_acc / gravity, band=(lo, hi), start=float(start),
        hand_point=float(hand_point),
    )


#: Old names (issue 14) that still import, with a DeprecationWarning.
__getattr__ = renamed(__name__, {"TremorTrajectory": "TremorResult"})
