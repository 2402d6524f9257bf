"""The run's memory estimate against the measured peak of a chunk's evaluation.

The measured figure is the :mod:`tracemalloc` peak of one ``evaluate_chunk`` call
(numpy's allocations; compiled kernels' scratch is not traced), after a warm-up
call. The estimate must bound it from above, within 10x. Measured ratios
(estimate / peak): static-opt 1.33, tremor 1.31, emg 1.31.
"""

from __future__ import annotations

import tracemalloc

import pytest
from study_helpers import emg_study

from carpus.study.definition import parse_study
from carpus.study.runner import estimate_resources
from carpus.study.sampling import draw_samples
from carpus.study.workflows import evaluate_chunk


def _peak(d) -> int:
    x = draw_samples(d)[: d.chunk_size]
    ids = list(range(len(x)))
    evaluate_chunk(d, 0, ids, x, 1)  # warm-up: caches, compiled kernels
    tracemalloc.start()
    try:
        evaluate_chunk(d, 0, ids, x, 1)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


STATIC = {"study": {"name": "m", "workflow": "static-opt", "samples": 4, "chunk_size": 4},
          "settings": {"rate": 10.0},
          "parameters": {"pcsa.ECU": {"dist": "uniform", "low": 6e-4, "high": 12e-4}}}
TREMOR = {"study": {"name": "m", "workflow": "tremor", "samples": 2, "chunk_size": 2},
          "settings": {"duration": 1.0, "output_step": 0.002, "start": 0.2},
          "parameters": {"tremor.B_FE": {"dist": "uniform", "low": 0.05, "high": 0.2}}}


@pytest.mark.parametrize("make", [lambda: parse_study(STATIC), lambda: parse_study(TREMOR),
                                  lambda: emg_study(samples=4, chunk=4)],
                         ids=["static-opt", "tremor", "emg"])
def test_chunk_estimate_bounds_the_measured_peak(make):
    d = make()
    peak = _peak(d)
    est = estimate_resources(d, workers=1)
    assert peak <= est.chunk_bytes <= 10 * peak, (peak, est.chunk_bytes)


def test_estimate_parts():
    d = parse_study({**STATIC, "study": {**STATIC["study"], "samples": 10**6, "chunk_size": 250}})
    est = estimate_resources(d, workers=2)
    assert est.design_bytes == 6 * 8 * 10**6 * 2
    assert est.concurrent_chunks == 2 and est.process_bytes == 2 * 200_000_000
    # 10^6 rows of 1 parameter, 10 outputs, status, id: 8 B each, plus the samples table
    assert est.disk_bytes == 8 * 10**6 * (2 * 1 + 10 + 3) + 4096 * (4000 + 1)
    assert est.memory_bytes == est.design_bytes + 2 * est.chunk_bytes + est.process_bytes
