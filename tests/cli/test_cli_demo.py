"""``carpus.cli.demo.run_demo``'s progress callback (the workflows replaced by stubs)."""

from __future__ import annotations

import carpus.cli.demo as demo


def test_run_demo_reports_each_part(tmp_path, monkeypatch):
    def stub(name):
        def part(output):
            (output / name).mkdir()
            yield f"{name}: done"
        return part

    monkeypatch.setattr(demo, "_workflow_parts", lambda: [("one", stub("one")), ("two", stub("two"))])
    calls = []
    lines = list(demo.run_demo(tmp_path / "d", progress=lambda d, t, info: calls.append((d, t, info["part"]))))
    assert calls == [(0, 5, "geometry"), (1, 5, "geometry"), (2, 5, "model view"), (3, 5, "one"),
                     (4, 5, "two"), (5, 5, "report")]
    assert "one: done" in lines and lines[-1].endswith("index.html")
    assert (tmp_path / "d" / "index.html").is_file()
    # without a callback the lines are the same
    assert [ln.replace("/d2", "/d") for ln in demo.run_demo(tmp_path / "d2")] == lines
