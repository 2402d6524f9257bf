"""The ``tremor`` study workflow: Yao 2012's FES tremor, a chunk of samples per core call.

Yao 2012 on the forward-dynamics core
(:func:`carpus.models.yao2012_tremor.simulate_yao2012`), one batched call per chunk
(a diverged member gets a status, the others run on), analysed by
:func:`carpus.dynamics.tremor.tremor_metrics`. Parameter paths, settings and outputs
are listed in :mod:`carpus.study.workflows`; this module implements the
:class:`~carpus.study.protocol.Workflow` protocol for them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError
from carpus.study.protocol import checked_settings

__all__ = ["METRICS", "SETTINGS", "WORKFLOW", "TremorWorkflow"]

FloatArray = NDArray[np.float64]

#: Settings and their defaults.
SETTINGS: Mapping[str, Any] = {"duration": 5.0, "output_step": 0.002, "rtol": 1e-6,
                               "atol": 1e-6, "moment_arms": "constant", "start": 0.5,
                               "band": [2.0, 15.0]}
#: Metrics per coordinate (``<metric>.<coordinate>``).
METRICS = ("dominant_frequency_hz", "rms_deg", "peak_to_peak_deg", "rms_acc_g", "range_deg")
#: Bytes per sample of a chunk: fixed part and per output step (measured with
#: tracemalloc on yao2012: 4.9 MB + 0.46 kB per step; x1.2 and x2 margins).
SAMPLE_BYTES, STEP_BYTES = 6.0e6, 1.0e3


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class TremorWorkflow:
    """Yao 2012's FES tremor as a study workflow (:class:`~carpus.study.protocol.Workflow`).

    Parameters are ``tremor.<field>`` of :class:`carpus.models.yao2012.Yao2012Parameters`;
    status 0 ok, 1 diverged.
    """

    name: str = "tremor"

    def settings(self, definition: Any, source: str = "study") -> dict[str, Any]:
        return checked_settings(definition, SETTINGS, source)

    def parameter_paths(self, definition: Any) -> tuple[str, ...]:
        from carpus.models.yao2012 import parameter_names

        return tuple(f"tremor.{n}" for n in parameter_names())

    def output_names(self, definition: Any) -> tuple[str, ...]:
        from carpus.models.yao2012 import COORDINATES

        return tuple(f"{k}.{c}" for k in METRICS for c in COORDINATES)

    def check(self, definition: Any, settings: Mapping[str, Any], source: str) -> None:
        if definition.model != "yao2012":
            raise CarpusError(f"{source}: workflow 'tremor' runs the model 'yao2012'; got "
                              f"{definition.model!r}")
        if definition.model_options:
            raise CarpusError(f"{source}: [model] options are not used by the tremor workflow; "
                              "use tremor.* parameters and [settings]")
        for key in ("duration", "output_step", "rtol", "atol"):
            v = settings[key]
            if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
                raise CarpusError(f"{source}: [settings] {key} must be > 0; got {v!r}")

    def check_sample(self, definition: Any, assignments: tuple[tuple[str, float], ...]) -> None:
        from carpus.models.yao2012 import Yao2012Parameters, with_overrides

        with_overrides(Yao2012Parameters(), {p.split(".", 1)[1]: v for p, v in assignments})

    def evaluate_chunk(self, definition: Any, values: FloatArray,
                       threads: int) -> dict[str, FloatArray]:
        from carpus.activation import StimulationProtocol
        from carpus.dynamics.tremor import tremor_metrics
        from carpus.models.yao2012 import COORDINATES, Yao2012Parameters
        from carpus.models.yao2012_tremor import simulate_yao2012

        s = self.settings(definition)
        names = [p.path.split(".", 1)[1] for p in definition.parameters]
        overrides = [dict(zip(names, map(float, row), strict=True)) for row in values]
        n = len(overrides)
        out = {f"{k}.{c}": np.full(n, np.nan) for k in METRICS for c in COORDINATES}
        protocol = StimulationProtocol.yao2012(duration=float(s["duration"]))
        # one core call for the chunk; a diverged member gets a status, the others run on
        traj = simulate_yao2012(Yao2012Parameters(), protocol, (0.0, float(s["duration"])),
                                batch=overrides, output_step=float(s["output_step"]),
                                rtol=float(s["rtol"]), atol=float(s["atol"]),
                                moment_arms=s["moment_arms"], threads=threads,
                                on_failure="report")
        status = (np.asarray(traj.status) != 0).astype(np.int64)
        good = np.flatnonzero(status == 0)
        if good.size:
            angles = np.asarray(traj.angles)[good]
            met = tremor_metrics(dataclasses.replace(
                traj, angles=angles, accelerations=np.asarray(traj.accelerations)[good]),
                start=float(s["start"]), band=tuple(s["band"]))
            rng = np.rad2deg(angles.max(axis=-2) - angles.min(axis=-2))
            cols = {"dominant_frequency_hz": met.dominant_frequency,
                    "rms_deg": np.rad2deg(met.rms),
                    "peak_to_peak_deg": np.rad2deg(met.peak_to_peak),
                    "rms_acc_g": met.rms_acceleration_g, "range_deg": rng}
            for k, arr in cols.items():
                for j, c in enumerate(COORDINATES):
                    out[f"{k}.{c}"][good] = arr[:, j]
        out["status"] = status
        return out

    def sample_bytes(self, definition: Any) -> float:
        s = self.settings(definition)
        steps = float(s["duration"]) / float(s["output_step"]) + 1.0
        return SAMPLE_BYTES + STEP_BYTES * steps


#: The registered instance.
WORKFLOW = TremorWorkflow()
