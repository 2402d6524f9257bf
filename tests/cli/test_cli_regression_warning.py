"""The built-in "UNVERIFIED placeholder" moment-arm regression says so on the console
(issue 16): one stderr line from ``carpus compare-datasets`` and from the demo's
comparison (the same ``run_comparison``); a user's own file gives no such line."""

from __future__ import annotations

from carpus.cli.main import main
from carpus.cli.static_opt import REGRESSION_WARNING


def test_regression_variant_warns_once_on_stderr(tmp_path, capsys):
    assert main(["compare-datasets", "--variant", "moment-arms=regression", "--rate", "20",
                 "-o", str(tmp_path / "cmp")]) == 0
    err = capsys.readouterr().err
    assert err.count(REGRESSION_WARNING) == 1 and "UNVERIFIED" in REGRESSION_WARNING
    assert "\n" not in REGRESSION_WARNING


def test_pcsa_variant_does_not_warn(tmp_path, capsys):
    from pathlib import Path

    pcsa = Path(__file__).resolve().parents[2] / "examples" / "data" / "pcsa.csv"
    assert main(["compare-datasets", "--variant", f"pcsa={pcsa}", "--rate", "20",
                 "-o", str(tmp_path / "cmp")]) == 0
    assert "UNVERIFIED" not in capsys.readouterr().err
