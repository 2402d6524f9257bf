"""Running studies: batched == single calls, resume after an interruption, local == Dask,
and every bad folder or scheduler gives a clear error without touching existing results."""

from __future__ import annotations

import dataclasses
import time
import warnings

import numpy as np
import pytest
from study_helpers import static_study, tremor_study

import carpus
from carpus.errors import CarpusError
from carpus.study.runner import run_study
from carpus.study.sampling import draw_samples
from carpus.study.store import StudyStore
from carpus.study.workflows import evaluate


class Interrupted(Exception):
    pass


def _same(a: dict, b: dict) -> None:
    """Same columns, same sample ids, statuses and parameter values (exactly), same outputs
    to round-off (SIMD reductions may differ in the last bit with memory alignment)."""
    assert list(a) == list(b)
    for k in a:
        if k in ("sample_id", "status") or "." in k and k.split(".")[0] in (
                "pcsa", "passive", "moment_arm_scale", "tremor"):
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        else:
            np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=1e-12, err_msg=k)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted serial run of the tiny static-opt study."""
    d = static_study()
    out = tmp_path_factory.mktemp("ref") / "study"
    s = run_study(d, out, workers=1)
    assert s.chunks_computed == d.n_chunks == 3 and s.samples_computed == 12
    return StudyStore.open(out).arrays()


def test_batched_static_opt_equals_single_calls():
    """The chunk's one batched QP solve gives what static_optimization gives per sample."""
    from carpus.models.variants import with_pcsa
    from carpus.optimization import (JointReactionLimits, ProxsuiteSolver,
                                     StaticOptimizationProblem, static_optimization)

    d = static_study(samples=3)
    d = dataclasses.replace(d, parameters=d.parameters[:2])  # pcsa.ECU, passive.k_flexion
    x = draw_samples(d)
    out = evaluate(d, x)
    base = carpus.load_model("monsabert2018")
    for i, (pcsa, k) in enumerate(x):
        m = with_pcsa(base, {"ECU": pcsa})
        pm = list(m.passive_moments)
        pm[0] = dataclasses.replace(pm[0], positive=dataclasses.replace(pm[0].positive, k=k))
        m = dataclasses.replace(m, passive_moments=tuple(pm))
        r = static_optimization(StaticOptimizationProblem(
            model=m, motion=carpus.sine_motion(m, rate=6.0), gravity=carpus.gravity_vector(m, "palm-down"),
            jrf=JointReactionLimits.monsabert2018()), ProxsuiteSolver(tolerance=1e-8))
        assert r.solved.all() and out["status"][i] == 0
        for j, name in enumerate(m.muscle_names):
            assert out[f"peak_force_N.{name}"][i] == pytest.approx(r.forces[:, j].max(), rel=1e-9, abs=1e-9)
        assert out["alpha_range_deg"][i] == pytest.approx(np.ptp(np.rad2deg(r.jrf_angles[:, 0])), abs=1e-9)


def test_loop_mode_equals_batched_mode():
    d = static_study(samples=4)
    x = draw_samples(d)
    loop = dataclasses.replace(d, settings={**d.settings, "batch": "loop"})
    a, b = evaluate(d, x), evaluate(loop, x)
    for k in a:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-9, atol=1e-9)


def test_interrupt_after_k_chunks_then_resume_is_identical(tmp_path, reference):
    d = static_study()
    out = tmp_path / "study"
    written = []

    def stop_after_two(index, path):
        written.append(index)
        if len(written) == 2:
            raise Interrupted

    with pytest.raises(Interrupted):
        run_study(d, out, workers=1, on_chunk=stop_after_two)
    store = StudyStore.open(out)
    assert store.completed() == [0, 1] and store.pending() == [2]
    before = {i: (out / "chunks" / f"chunk-{i:06d}.parquet").stat().st_mtime_ns for i in (0, 1)}
    s = run_study(d, out, workers=1)
    assert (s.chunks_computed, s.chunks_skipped) == (1, 2)
    assert before == {i: (out / "chunks" / f"chunk-{i:06d}.parquet").stat().st_mtime_ns for i in (0, 1)}
    res = StudyStore.open(out).arrays()
    assert list(res["sample_id"]) == list(range(12))  # none lost, none duplicated
    _same(res, reference)
    again = run_study(d, out, workers=1)  # complete: nothing recomputed
    assert again.chunks_computed == 0 and again.chunks_skipped == 3


def test_killed_run_leaves_only_complete_chunks(tmp_path, reference):
    """A crash mid-write leaves a temporary file, which the next run removes."""
    d = static_study()
    out = tmp_path / "study"
    with pytest.raises(Interrupted):
        run_study(d, out, workers=1, on_chunk=lambda i, p: (_ for _ in ()).throw(Interrupted))
    stale = out / "chunks" / ".chunk-000001.parquet.abcdef012345.tmp"
    stale.write_bytes(b"half a parquet file")
    run_study(d, out, workers=1)
    assert not stale.exists()
    _same(StudyStore.open(out).arrays(), reference)


def test_process_pool_matches_serial(tmp_path, reference):
    s = run_study(static_study(), tmp_path / "pool", workers=2)
    assert s.backend == "process-pool" and s.chunks_computed == 3
    _same(StudyStore.open(tmp_path / "pool").arrays(), reference)


def test_dask_local_cluster_matches_serial(tmp_path, reference):
    """Same seed, same samples and results on a LocalCluster started here, via its address."""
    from distributed import Client, LocalCluster

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # start-up notices of distributed (ports, bokeh)
        cluster = LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                               protocol="tcp", dashboard_address=None)
    try:
        s = run_study(static_study(), tmp_path / "dask", scheduler=cluster.scheduler_address,
                      timeout=5.0)
        assert s.backend == "dask" and s.chunks_computed == 3
        _same(StudyStore.open(tmp_path / "dask").arrays(), reference)
        with Client(cluster) as client:  # an existing client, resumed after an interruption
            d = tremor_study()
            with pytest.raises(Interrupted):
                run_study(d, tmp_path / "tr", client=client,
                          on_chunk=lambda i, p: (_ for _ in ()).throw(Interrupted))
            run_study(d, tmp_path / "tr", client=client)
            run_study(d, tmp_path / "tr_serial", workers=1)
            _same(StudyStore.open(tmp_path / "tr").arrays(), StudyStore.open(tmp_path / "tr_serial").arrays())
    finally:
        cluster.close()


def test_tremor_study_outputs(tmp_path):
    d = tremor_study()
    run_study(d, tmp_path / "t", workers=1)
    res = StudyStore.open(tmp_path / "t").arrays()
    assert np.all(res["status"] == 0)
    np.testing.assert_allclose(res["dominant_frequency_hz.flexion"], 5.0, atol=0.3)
    order = np.argsort(res["tremor.B_FE"])  # more damping, less tremor
    assert res["rms_deg.flexion"][order[0]] > res["rms_deg.flexion"][order[-1]]


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    t = time.perf_counter()
    with pytest.raises(CarpusError, match=r"cannot reach the Dask scheduler at tcp://127.0.0.1:9 within 1 s"):
        run_study(static_study(), tmp_path / "x", scheduler="tcp://127.0.0.1:9", timeout=1.0)
    assert time.perf_counter() - t < 8.0
    assert not (tmp_path / "x").exists()


def test_folder_with_other_study_or_files_is_refused(tmp_path):
    out = tmp_path / "study"
    run_study(static_study(samples=4), out, workers=1)
    files = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(CarpusError, match="holds a different study"):
        run_study(static_study(samples=4, seed=8), out, workers=1)
    assert files == {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}  # untouched
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("x")
    with pytest.raises(CarpusError, match="not empty and holds no study"):
        run_study(static_study(), other, workers=1)
    with pytest.raises(CarpusError, match="not a study folder"):
        StudyStore.open(other)


def test_existing_chunk_is_never_overwritten(tmp_path):
    d = static_study(samples=4)
    out = tmp_path / "s"
    run_study(d, out, workers=1)
    store = StudyStore.open(out)
    with pytest.raises(CarpusError, match="never overwritten"):
        store.write_chunk({"chunk": 0, "sample_id": np.arange(4), "values": np.zeros((4, 3)),
                           "outputs": {k: np.zeros(4) for k in ["status", *store.manifest["outputs"]]}})
    with pytest.raises(CarpusError, match="workers must be"):
        run_study(d, out, workers=0)
