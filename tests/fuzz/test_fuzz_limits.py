"""The fuzz suite's hang guard stops a case that keeps computing (issue 17)."""

from __future__ import annotations

import pytest

from fuzz import fuzz_limits
from fuzz.fuzz_limits import CaseHung, bounded_run


def test_a_hanging_case_is_stopped_with_its_input(monkeypatch):
    monkeypatch.setattr(fuzz_limits, "CPU_LIMIT_S", 0.2)
    with pytest.raises(CaseHung, match=r"used 0.2 s of CPU without ending \(a hang\): "
                                       r"\['static-opt'"):
        with bounded_run(["static-opt", "--sine", "1e6"]):
            x = 0
            while True:  # a Python-level busy loop, as the hanging cases were
                x += 1
    with bounded_run("quick"):  # a case within the limit is untouched, the timer disarmed
        sum(range(10**6))
    assert fuzz_limits.DURATIONS[-1][1] == "'quick'"
