"""Static optimisation of a long motion runs in bounded memory (issue 17).

Solving 10^6 frames (about 6 minutes) is a benchmark's size, not a test's; what makes
it possible is that memory grows with the frames only by what the run keeps (motion,
result, tables: :func:`carpus.cli.static_opt._kept_bytes`), while the QP work
(proxsuite's per-problem workspaces, about 21 KB a frame) is bounded by one chunk of
:data:`~carpus.cli.static_opt.CHUNK_FRAMES` frames. The truth is the process's peak
resident memory (``ru_maxrss``), measured in a fresh subprocess: solving 16 chunks of
250 frames after one chunk raised it by 1.5 MB (the estimate of what is kept: 2.75 MB),
while the same 4000 frames in one batch raised it by 92 MB. From these two numbers
the memory of 10^6 frames follows, and the memory guard's estimate must cover it.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from carpus.cli import static_opt as so

SCRIPT = r"""
import json, sys
import carpus
import carpus.cli.static_opt as so
from carpus.cli.static_opt import _motion, _problem

model = carpus.load_model("monsabert2018")
chunk, k = int(sys.argv[1]), int(sys.argv[2])


def peak():  # the resident-set high-water mark (bytes, Linux's VmHWM)
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmHWM"))


def reset_peak():
    # the high-water mark afresh at the current RSS (Linux >= 4.0): the first call's
    # numba compile, whose peak exceeds a run's, must not hide the runs
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def run(n_frames, chunk_frames):
    so.CHUNK_FRAMES = chunk_frames
    motion = _motion(model, None, 70.0, float(n_frames - 1))  # the 1-s sine task
    result = so._solve(_problem(model, motion, "palm-down", True), None)
    assert len(result.t) == n_frames
    return int(result.solved.sum())


run(chunk, chunk)  # one chunk's work (and the compile): the baseline
reset_peak()
a = peak()
solved_chunked = run(k * chunk, chunk)
b = peak()
reset_peak()
b0 = peak()
solved_whole = run(k * chunk, 10**9)
c = peak()
print(json.dumps({"chunked": b - a, "whole": c - b0, "solved": [solved_chunked, solved_whole]}))
"""

CHUNK, K = 250, 16


def test_memory_grows_by_the_kept_results_only_so_10_6_frames_fit(monsabert):
    if not sys.platform.startswith("linux"):
        pytest.skip("VmHWM and clear_refs are Linux's")
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(CHUNK), str(K)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    n = CHUNK * K
    assert got["solved"] == [n, n]  # the task is feasible at every frame, both ways
    kept = so._kept_bytes(n, monsabert)
    # chunked: the peak grows by what is kept (measured 1.5 MB; estimate 2.75 MB) ...
    assert got["chunked"] <= 2 * kept, got
    # ... whereas one batch grows by the QP work of every frame (measured 92 MB)
    assert got["whole"] >= 10 * max(got["chunked"], 1.0), got
    work_per_frame = got["whole"] / (n - CHUNK)
    assert work_per_frame <= so._WORK_BYTES * (monsabert.n_muscles + monsabert.n_dof)
    # 10^6 frames: kept results at the measured rate + one chunk of work, within the
    # guard's estimate, which a 2 GiB limit accepts
    frames = 10**6
    measured = got["chunked"] / (n - CHUNK) * frames + work_per_frame * so.CHUNK_FRAMES
    estimate = so._kept_bytes(frames, monsabert) + so._work_bytes(frames, monsabert)
    assert measured <= estimate <= 2 * 1024**3, (measured, estimate)
    so._check_size(frames, monsabert, "2G", "lower --rate")  # not refused
