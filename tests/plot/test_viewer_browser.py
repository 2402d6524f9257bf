"""The viewer in a real browser: headless Chromium loads model.html (offline), draws the
muscle paths, moving a slider (``#frame=``, the sliders' own handler) changes the picture,
and the page logs no JavaScript error. Skips, saying why, when Debian's chromium is not
installed; ``.ci/run`` prints which browser it found and makes a missing one an error
where it found one."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from helpers import NO_CHROMIUM, require_chromium

import carpus
from carpus.plot.viewer import write_model_html

#: ``.ci/run`` sets CARPUS_REQUIRE_BROWSER=1 when it finds chromium: then a missing
#: browser fails these tests instead of skipping them.
CHROMIUM = require_chromium()
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
ERRORS = re.compile(r"Uncaught|TypeError|ReferenceError|SyntaxError|RangeError|"
                    r"Failed to load resource|net::ERR_")


def _shot(url: str, png: Path) -> tuple[np.ndarray, str]:
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
           "--enable-unsafe-swiftshader", "--enable-logging=stderr", "--v=0",
           "--window-size=1000,800", "--virtual-time-budget=10000", f"--screenshot={png}", url]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert png.exists(), run.stderr[-2000:]
    import matplotlib.image as mpimg

    console = "\n".join(ln for ln in run.stderr.splitlines() if "CONSOLE" in ln)
    return mpimg.imread(png)[..., :3], console


def _coloured(img: np.ndarray) -> np.ndarray:
    """Pixels with a saturated colour (muscles, axes, wraps; not the grey/white/blue-grey
    background and grid)."""
    mx, mn = img.max(axis=-1), img.min(axis=-1)
    return (mx - mn) > 0.25


def test_model_html_draws_the_paths_and_a_slider_moves_them(tmp_path):
    page = write_model_html(carpus.load_model("monsabert2018"), tmp_path / "model.html", steps=5)
    base, log0 = _shot(page.as_uri(), tmp_path / "base.png")
    moved, log1 = _shot(page.as_uri() + "#frame=g0_0", tmp_path / "moved.png")
    for log in (log0, log1):
        bad = [ln for ln in log.splitlines() if ERRORS.search(ln)]
        assert not bad, bad
    scene = (slice(60, 700), slice(150, 850))  # the 3-D scene (rows, columns) of the window
    c0 = _coloured(base[scene])
    # measured: 1.7 % of the scene's pixels are coloured (an empty scene has none)
    assert c0.mean() > 0.002, c0.mean()
    diff = np.abs(base[scene] - moved[scene]).max(axis=-1) > 0.2
    assert diff.mean() > 0.002, diff.mean()  # flexion 0 -> -90 deg: measured 1.3 % changed


def test_a_javascript_error_would_be_seen(tmp_path):
    """The console check above is not vacuous: a page with an error shows it."""
    page = tmp_path / "bad.html"
    page.write_text("<html><body><script>notDefinedAnywhere();</script></body></html>")
    _, log = _shot(page.as_uri(), tmp_path / "bad.png")
    assert ERRORS.search(log), log
