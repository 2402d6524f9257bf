"""Small synthetic models with known geometry, for the geometry tests; the headless
browser of the browser tests (:func:`require_chromium`)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from carpus import compile
from carpus.spec import (
    CoordinateSpec,
    HingeSpec,
    ModelSpec,
    MuscleSpec,
    PathCondition,
    PathPointSpec,
    PointPathSpec,
    PolynomialPathSpec,
    SegmentSpec,
    WrapCylinderSpec,
    WrapSpec,
)


def two_link_spec() -> ModelSpec:
    """Forearm (ground) → carpus (oblique hinge) → hand (second, non-orthogonal hinge)."""
    a1 = (1.0, 0.2, 0.1)
    a2 = (0.15, 0.1, 1.0)
    return ModelSpec(
        name="two_link",
        coordinates=[CoordinateSpec("flexion"), CoordinateSpec("deviation"), CoordinateSpec("extra")],
        segments=[
            SegmentSpec("forearm"),
            SegmentSpec("carpus", "forearm", [HingeSpec("flexion", a1, (0.0, 0.0, 0.01), 0.5)],
                        offset=(0.0, -0.01, 0.0)),
            SegmentSpec("hand", "carpus",
                        [HingeSpec("flexion", a1, (0.0, 0.01, 0.01), 0.5),
                         HingeSpec("deviation", a2, (0.003, 0.0, 0.0))],
                        offset=(0.0, -0.02, 0.0)),
        ],
        muscles=[
            MuscleSpec("straight", PointPathSpec([
                PathPointSpec("forearm", (0.01, 0.25, 0.02)),
                PathPointSpec("forearm", (0.012, 0.02, 0.015)),
                PathPointSpec("carpus", (0.01, -0.005, 0.012)),
                PathPointSpec("hand", (0.02, -0.04, 0.01)),
            ]), 100.0, 0.05, 0.2),
            MuscleSpec("conditional", PointPathSpec([
                PathPointSpec("forearm", (-0.01, 0.25, -0.02)),
                PathPointSpec("forearm", (-0.012, 0.02, -0.015),
                              condition=PathCondition("flexion", (-0.3, 0.4))),
                PathPointSpec("carpus", (-0.01, -0.002, -0.012),
                              condition=PathCondition("deviation", (0.0, 1.0))),
                PathPointSpec("hand", (-0.02, -0.04, -0.01)),
            ]), 100.0, 0.05, 0.2),
            MuscleSpec("wrapped", PointPathSpec(
                [PathPointSpec("forearm", (0.0, 0.2, 0.012)),
                 PathPointSpec("hand", (0.005, -0.05, 0.004))],
                [WrapSpec(0, ["carpal", "retinaculum"])],
            ), 100.0, 0.05, 0.2),
            MuscleSpec("wrapped_on_hand", PointPathSpec(
                [PathPointSpec("forearm", (0.0, 0.2, -0.012)),
                 PathPointSpec("hand", (0.0, -0.06, -0.008))],
                [WrapSpec(0, ["hand_cyl"])],
            ), 100.0, 0.05, 0.2),
            MuscleSpec("surrogate", PolynomialPathSpec(
                ["flexion", "deviation"], [[0, 0], [1, 0], [2, 0], [1, 1], [0, 3]],
                [0.25, -0.012, 0.003, 0.002, -0.001]), 50.0, 0.05, 0.2),
        ],
        wrap_cylinders=[
            WrapCylinderSpec("carpal", "forearm", (0.0, -0.005, 0.0), (1.0, 0.2, 0.1), 0.008,
                             side=(0.0, 0.0, 1.0)),
            WrapCylinderSpec("retinaculum", "forearm", (0.0, -0.01, 0.02), (1.0, 0.2, 0.1), 0.004,
                             side=(0.0, 0.0, -1.0)),
            WrapCylinderSpec("hand_cyl", "carpus", (0.0, -0.01, 0.0), (1.0, 0.0, 0.0), 0.006,
                             side=(0.0, 0.0, -1.0)),
        ],
    )


def two_link():
    return compile(two_link_spec())


def random_poses(n: int, n_dof: int, seed: int = 0, scale: float = 1.2) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-scale, scale, size=(n, n_dof))


#: Why a browser test is skipped when :func:`require_chromium` finds no browser.
NO_CHROMIUM = ("headless browser test skipped: Debian's chromium is not installed (no "
               "$CARPUS_CHROMIUM, no chromium on the PATH, no /usr/bin/chromium; "
               "apt-get install -y chromium)")


def find_chromium() -> Path | None:
    """``$CARPUS_CHROMIUM``, else ``chromium`` on the PATH, else Debian's /usr/bin/chromium
    (the order of ``.ci/run``, which exports the one it finds as ``CARPUS_CHROMIUM``)."""
    for candidate in (os.environ.get("CARPUS_CHROMIUM"), shutil.which("chromium"), "/usr/bin/chromium"):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return Path(candidate)
    return None


def require_chromium() -> Path | None:
    """:func:`find_chromium`; None (the caller skips, with :data:`NO_CHROMIUM`) when there
    is none, except under ``CARPUS_REQUIRE_BROWSER=1`` (set by ``.ci/run`` when it found
    one): then a missing browser is a RuntimeError, not a skip."""
    found = find_chromium()
    if found is None and os.environ.get("CARPUS_REQUIRE_BROWSER") == "1":
        raise RuntimeError("CARPUS_REQUIRE_BROWSER=1 but no chromium found ($CARPUS_CHROMIUM, PATH, "
                           "/usr/bin/chromium)")
    return found
