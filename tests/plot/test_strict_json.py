"""Every JSON carpus writes is strict: non-finite floats become null with a reason."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from carpus.io import write_json
from carpus.io.outputs import json_text, strict_json


def _fail(token):
    raise AssertionError(f"non-strict JSON token {token}")


def test_non_finite_values_become_null_with_a_status():
    doc = {"r": float("nan"), "rate": np.float64(np.inf), "ok": 1.5,
           "series": np.array([1.0, np.nan, -np.inf]),
           "nested": [{"x": float("nan")}], "given": float("nan"), "given_status": "no cycle"}
    out = json.loads(json_text(doc), parse_constant=_fail)
    assert out["r"] is None and out["r_status"] == "not computed (NaN)"
    assert out["rate"] is None and out["rate_status"] == "not finite (+inf)"
    assert out["ok"] == 1.5 and "ok_status" not in out
    assert out["series"] == [1.0, None, None]
    assert out["series_status"].startswith("2 of 3 values")
    assert out["nested"] == [{"x": None, "x_status": "not computed (NaN)"}]
    assert out["given_status"] == "no cycle"  # the caller's reason wins
    # Python's default writer would have produced the bare tokens the issue reports
    with pytest.raises(AssertionError, match="non-strict JSON token NaN"):
        json.loads(json.dumps({"r": doc["r"]}), parse_constant=_fail)


def test_write_json_is_strict_and_keeps_finite_values_exact(tmp_path):
    x = 0.1 + 0.2
    p = write_json({"x": x, "n": np.int64(3), "flag": np.bool_(True), "t": (1, 2)},
                   tmp_path / "a.json")
    d = json.loads(p.read_text(), parse_constant=_fail)
    assert d == {"x": x, "n": 3, "flag": True, "t": [1, 2]}
    assert not math.isnan(d["x"])


def test_unserialisable_values_raise_named_errors():
    with pytest.raises(TypeError, match="object is not JSON serialisable"):
        strict_json({"a": object()})
    with pytest.raises(TypeError, match="keys must be strings"):
        strict_json({1: 2})
