"""Fuzzing ``carpus study run`` with study TOML, valid and hostile, in-process.

Every generated case goes through ``carpus.cli.main.main(["study", "run", ...])`` and
must end in one of two ways:

* exit 0: the study folder is complete, every parameter value is finite, every row
  with status 0 has finite outputs, and no temporary file, lock or corrupt file is
  left;
* exit 2: exactly one line on stderr, ``carpus: error: ...``, no traceback, and no
  file or folder left behind (the definition is validated and the run's memory
  estimated before anything is created).

The cases: the issue's study TOML (binary, not UTF-8, rate 0/NaN/inf, a duration
below the analysis start, an infinite or enormous duration, 10^9 samples) as
explicit examples; valid tiny static-opt studies; and those studies with one field
replaced by a hostile value (wrong type, NaN, infinity, zero, negative, huge,
empty), a key removed or added, or the text cut, corrupted or made binary. Runs use
``--max-memory 64M`` so a case that asks for a large run is refused rather than run.

``CARPUS_FUZZ_EXAMPLES`` sets the number of generated cases (default 100; nightly,
e.g., 2000).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from carpus.cli.main import main
from fuzz.fuzz_limits import bounded_run

pytest.importorskip("pyarrow")

N_EXAMPLES = int(os.environ.get("CARPUS_FUZZ_EXAMPLES", "100"))


# ----------------------------------------------------------------------------- TOML writer
def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_value(str(k))} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def to_toml(doc: dict[str, Any]) -> str:
    """A document of tables of scalars, lists and inline tables as TOML text."""
    lines = []
    for section, table in doc.items():
        if not isinstance(table, dict):
            lines.append(f"{section} = {_value(table)}")
            continue
        lines.append(f"[{section}]")
        lines += [f"{_value(str(k))} = {_value(v)}" for k, v in table.items()]
        lines.append("")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- strategies
PARAMETERS = {
    "pcsa.ECU": {"dist": "uniform", "low": 6e-4, "high": 12e-4},
    "pcsa.FCU": {"dist": "uniform", "low": 5e-4, "high": 9e-4},
    "passive.k_flexion": {"dist": "lognormal", "median": 0.3, "sigma": 0.2},
    "moment_arm_scale.FCR": {"dist": "normal", "mean": 1.0, "sd": 0.05, "low": 0.8, "high": 1.2},
    "model.sigma_max": {"dist": "choice", "values": [5.0e5, 6.1e5, 7.0e5]},
}


@st.composite
def valid_docs(draw) -> dict[str, Any]:
    """Tiny static-opt studies (at most 4 samples of at most 4 frames)."""
    method = draw(st.sampled_from(["lhs", "sobol", "saltelli"]))
    samples = draw(st.sampled_from([1, 2, 4]) if method != "lhs" else st.integers(1, 4))
    if method == "saltelli":
        samples = 1
    names = draw(st.lists(st.sampled_from(sorted(PARAMETERS)), min_size=1, max_size=2, unique=True))
    doc: dict[str, Any] = {
        "study": {"name": draw(st.text("abcxyz-_ é", min_size=1, max_size=12)),
                  "workflow": "static-opt", "samples": samples, "method": method,
                  "seed": draw(st.integers(0, 2**32)), "chunk_size": draw(st.integers(1, 5))},
        "settings": {"rate": draw(st.sampled_from([1.0, 2.0, 3.0])),
                     "amplitude_deg": draw(st.floats(-70.0, 70.0)),
                     "posture": draw(st.sampled_from(["palm-down", "neutral"]))},
        "parameters": {n: dict(PARAMETERS[n]) for n in names},
    }
    if draw(st.booleans()):
        doc["outputs"] = {"names": ["alpha_range_deg", "peak_force_N.ECU"]}
    return doc


HOSTILE = st.one_of(
    st.sampled_from([0, -1, 0.0, -0.0, -1e-9, 1e-300, 1e300, 1e9, 10**9, 2**63 - 1,
                     -(2**63), math.nan, math.inf, -math.inf, "", "x", "4", "nan", True, False,
                     [], [1, 2], {}, {"a": 1}, "\u202e", "a" * 300]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**63), 2**63 - 1),
    st.text(max_size=8),
)

# (section, key) positions a hostile value can replace; tremor ones come with a
# tremor study
POSITIONS = [("study", k) for k in ("name", "workflow", "samples", "method", "seed",
                                    "chunk_size")] + \
            [("settings", k) for k in ("rate", "amplitude_deg", "posture", "jrf", "tolerance",
                                       "batch")]
TREMOR_POSITIONS = [("settings", k) for k in ("duration", "output_step", "start", "rtol",
                                              "atol", "band", "moment_arms")]


def _tremor(doc: dict[str, Any]) -> dict[str, Any]:
    return {"study": {**doc["study"], "workflow": "tremor", "method": "lhs",
                      "samples": doc["study"]["samples"]},
            "settings": {"duration": 0.3, "output_step": 0.004, "start": 0.1},
            "parameters": {"tremor.B_FE": {"dist": "uniform", "low": 0.05, "high": 0.2}}}


@st.composite
def hostile_docs(draw) -> dict[str, Any]:
    doc = draw(valid_docs())
    how = draw(st.sampled_from(["replace", "replace", "tremor", "drop", "extra", "dist"]))
    if how == "tremor":
        doc = _tremor(doc)
        sec, key = draw(st.sampled_from(TREMOR_POSITIONS))
        doc[sec][key] = draw(HOSTILE)
    elif how == "replace":
        sec, key = draw(st.sampled_from(POSITIONS))
        doc[sec][key] = draw(HOSTILE)
    elif how == "drop":
        sec = draw(st.sampled_from(["study", "parameters"]))
        if sec == "study":
            doc["study"].pop(draw(st.sampled_from(["workflow", "samples"])))
        else:
            doc["parameters"] = {}
    elif how == "extra":
        sec = draw(st.sampled_from(["study", "settings", "outputs", "bogus"]))
        doc.setdefault(sec, {})[draw(st.text("abcdefgh_", min_size=1, max_size=6))] = draw(HOSTILE)
    else:
        name = next(iter(doc["parameters"]))
        table = doc["parameters"][name]
        key = draw(st.sampled_from(sorted(table) + ["dist", "extra"]))
        table[key] = draw(HOSTILE)
    return doc


@st.composite
def raw_texts(draw) -> bytes:
    """Valid text cut short, with a byte changed, prefixed by binary, or random bytes."""
    text = to_toml(draw(valid_docs())).encode("utf-8")
    how = draw(st.sampled_from(["cut", "byte", "binary", "random", "latin1"]))
    if how == "cut":
        return text[: draw(st.integers(0, len(text) - 1))]
    if how == "byte":
        i = draw(st.integers(0, len(text) - 1))
        return text[:i] + bytes([draw(st.integers(0, 255))]) + text[i + 1:]
    if how == "binary":
        return b"\x00\x01\x02\xff" + text
    if how == "latin1":
        return text.replace(b"[study]", "[study]\n# caf\u00e9".encode("latin-1"), 1)
    return draw(st.binary(max_size=200))


# ----------------------------------------------------------------------------- the check
def check_case(data: bytes) -> None:
    """Run one study file through the CLI and check the exit contract."""
    with tempfile.TemporaryDirectory() as tmp:
        tmpdir = Path(tmp)
        path = tmpdir / "study.toml"
        path.write_bytes(data)
        out = tmpdir / "out"
        stdout, stderr = io.StringIO(), io.StringIO()
        with bounded_run(data), contextlib.redirect_stdout(stdout), \
                contextlib.redirect_stderr(stderr):
            code = main(["study", "run", str(path), "-o", str(out), "--workers", "1",
                         "--max-memory", "64M"])
        err = stderr.getvalue()
        assert "Traceback" not in err + stdout.getvalue()
        if code == 2:
            lines = err.splitlines()
            assert len(lines) == 1 and lines[0].startswith("carpus: error: "), err
            assert sorted(p.name for p in tmpdir.iterdir()) == ["study.toml"], \
                (err, sorted(p.name for p in tmpdir.rglob("*")))
            return
        assert code == 0, (code, err)
        from carpus.study.store import StudyStore

        store = StudyStore.open(out)
        assert store.status()["complete"]
        res = store.arrays()
        for p in store.definition.parameter_paths:
            assert np.all(np.isfinite(res[p])), p
        ok = res["status"] == 0
        for name in store.manifest["outputs"]:
            assert np.all(np.isfinite(res[name][ok])), name
        left = [p.name for p in out.rglob("*") if p.name.endswith((".tmp", ".corrupt", ".lock"))]
        assert left == []


SETTINGS = settings(max_examples=N_EXAMPLES, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

ISSUE_SO = {"study": {"name": "issue", "workflow": "static-opt", "samples": 2, "chunk_size": 2},
            "settings": {"rate": 2.0},
            "parameters": {"pcsa.ECU": {"dist": "uniform", "low": 6e-4, "high": 12e-4}}}
ISSUE_TR = _tremor(ISSUE_SO)


def _with(doc: dict[str, Any], section: str, **values: Any) -> bytes:
    d = {k: dict(v) for k, v in doc.items()}
    d[section].update(values)
    return to_toml(d).encode("utf-8")


@SETTINGS
@given(st.one_of(valid_docs().map(lambda d: to_toml(d).encode("utf-8")),
                 hostile_docs().map(lambda d: to_toml(d).encode("utf-8")),
                 raw_texts()))
@example(b"\x00\x01binary\xff\xfe" * 8)                              # binary
@example("[study]\nname = \"caf\u00e9\"\n".encode("latin-1"))       # not UTF-8
@example(_with(ISSUE_SO, "settings", rate=0.0))
@example(_with(ISSUE_SO, "settings", rate=math.nan))
@example(_with(ISSUE_SO, "settings", rate=math.inf))
@example(_with(ISSUE_TR, "settings", duration=0.05))                 # below the analysis start
@example(_with(ISSUE_TR, "settings", duration=math.inf))
@example(_with(ISSUE_TR, "settings", duration=1e12))                 # enormous
@example(_with(ISSUE_SO, "study", samples=10**9))
@example(_with(ISSUE_SO, "settings", rate=1e9))
@example(to_toml(ISSUE_SO).encode("utf-8"))                          # valid
def test_study_run_on_any_toml_exits_0_or_one_line_2(data: bytes) -> None:
    check_case(data)
