"""``carpus report`` and the demo's ``index.html``: every link and image resolves, every
part of the demo is linked, every JSON the demo writes is strict, user errors are one line."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path
from urllib.parse import unquote

from carpus.cli.main import main


def _fail(token):
    raise AssertionError(f"non-strict JSON token {token}")


def _links(page: str) -> list[str]:
    return [unquote(h) for h in re.findall(r'href="([^"#][^"]*)"', page)]


def _check_page(page_path: Path) -> str:
    page = page_path.read_text(encoding="utf-8")
    assert not re.search(r"""<(script|img|link)[^>]+(src|href)=["']https?:""", page)
    for href in _links(page):
        assert (page_path.parent / href).is_file(), f"broken link {href}"
    for data in re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", page):
        assert base64.b64decode(data)[:4] == b"\x89PNG"
    return page


def test_demo_index_links_every_part(demo_run):
    out, lines = demo_run
    assert any("index.html" in line for line in lines)
    page = _check_page(out / "index.html")
    parts = {p.parent.relative_to(out).as_posix() for p in out.glob("*/**/summary.json")}
    for part in parts | {"tremor", "emg/prediction", "static_opt/palm-down", "hdemg/decomposition"}:
        assert f">{part} <small>" in page, part
    assert 'href="model.html"' in page
    pngs = sorted(out.rglob("*.png"))
    assert page.count("data:image/png;base64,") == len(pngs)
    for want in ("palm-down: ECRL peak", "Fig. 3 axis -20…50", "participant mean R, held-out",
                 "FE excursion, smallest"):
        assert want in page
    assert (out / "model.png").stat().st_size > 10_000
    html = (out / "model.html").read_text(encoding="utf-8")
    assert "var state = [" in html and not re.search(r"<script[^>]+src=[\"']https?:", html)


def test_every_json_the_demo_writes_is_strict(demo_run):
    out, _ = demo_run
    files = sorted(out.rglob("*.json"))
    assert len(files) >= 10
    for f in files:
        json.loads(f.read_text(encoding="utf-8"), parse_constant=_fail)


def test_report_of_one_folder_elsewhere(demo_run, tmp_path, capsys):
    out, _ = demo_run
    target = tmp_path / "reports" / "so.html"
    assert main(["report", str(out / "static_opt" / "palm-down"), "-o", str(target)]) == 0
    page = _check_page(target)  # links are relative to the page's folder
    assert "palm-down: FCU at 0.75 s" in page and "forces.sto" in page
    assert main(["report", str(out / "tremor"), "-o", str(tmp_path / "t.html")]) == 0
    assert "Fig. 4 axis -300…400" in _check_page(tmp_path / "t.html")


def test_user_errors_are_one_line(tmp_path, capsys):
    for argv, msg in ((["report", str(tmp_path / "none")], "no such folder"),
                      (["report", str(tmp_path), "-o", str(tmp_path / "r.txt")],
                       "expected an .html file name"),
                      (["report", str(tmp_path)], "no results to report")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert msg in err and err.count("\n") == 1, err


def test_demo_index_loads_in_a_browser(demo_run, tmp_path):
    """Headless Chromium loads index.html: its figures render, no console error."""
    import pytest
    from helpers import NO_CHROMIUM, require_chromium

    chromium = require_chromium()  # .ci/run's order: $CARPUS_CHROMIUM, then the PATH
    if chromium is None:
        pytest.skip(NO_CHROMIUM)
    import subprocess

    import matplotlib.image as mpimg

    out, _ = demo_run
    png = tmp_path / "index.png"
    run = subprocess.run([str(chromium), "--headless", "--no-sandbox", "--disable-gpu",
                          "--enable-logging=stderr", "--v=0", "--window-size=1100,3000",
                          "--virtual-time-budget=5000", f"--screenshot={png}",
                          (out / "index.html").as_uri()],
                         capture_output=True, text=True, timeout=120, check=False)
    console = [ln for ln in run.stderr.splitlines() if "CONSOLE" in ln]
    assert not [ln for ln in console if re.search(r"Uncaught|Error|Failed to load|ERR_", ln)]
    img = mpimg.imread(png)[..., :3]
    # measured: 0.56 % of the first 3000 px rows are coloured (figures); a blank page has 0
    assert (img.max(axis=-1) - img.min(axis=-1) > 0.25).mean() > 0.001


def test_browser_discovery_follows_ci_run(tmp_path, monkeypatch):
    """The browser tests look where .ci/run looks: ``$CARPUS_CHROMIUM`` first, then
    ``chromium`` on the PATH; none with CARPUS_REQUIRE_BROWSER=1 is an error, not a skip."""
    import os

    import pytest
    from helpers import find_chromium, require_chromium

    on_path, chosen = tmp_path / "bin" / "chromium", tmp_path / "chosen-chromium"
    on_path.parent.mkdir()
    for exe in (on_path, chosen):
        exe.write_text("#!/bin/sh\n")
        exe.chmod(0o755)
    monkeypatch.setenv("PATH", str(on_path.parent) + os.pathsep + os.environ.get("PATH", ""))
    monkeypatch.setenv("CARPUS_CHROMIUM", str(chosen))
    assert find_chromium() == chosen
    monkeypatch.delenv("CARPUS_CHROMIUM")
    assert find_chromium() == on_path
    if not Path("/usr/bin/chromium").exists():
        monkeypatch.setenv("PATH", str(tmp_path / "empty"))
        monkeypatch.setenv("CARPUS_REQUIRE_BROWSER", "1")
        with pytest.raises(RuntimeError, match="CARPUS_REQUIRE_BROWSER=1 but no chromium"):
            require_chromium()
