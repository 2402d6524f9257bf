"""MJCF from OpenSim files and the documented MJCF choices, checked with MuJoCo.

``osim_wraps="approximate"`` writes OpenSim wrap cylinders and spheres as MuJoCo wrap
geoms; MuJoCo then computes the tendon lengths independently. Measured on ``arm26.osim``
(200 random poses over the coordinate ranges, carpus = OpenSim's rules, which agree with
OpenSim 4.6 to 1e-15 m, docs/osim_wraps.md): BICshort (no wrap) 2.8e-16 m; TRIlat and
TRImed over the TRI cylinder 2.1e-6 m at most (median 1e-16); BRA 2.3e-5 m; TRIlong and
BIClong, whose ellipsoids MuJoCo cannot wrap and which are left out, 10 mm and 16 mm.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import carpus
from carpus.errors import SpecError
from carpus.io.mjcf_write import MJCFWarning, mjcf_document, mujoco_path_geometry, one_cylinder_per_piece
from carpus.io.osim import read_osim
from carpus.models import model_spec
from carpus.models.variants import with_cylinders


def arm26(opensim_dir):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_osim(opensim_dir / "arm26.osim")


def test_arm26_refused_by_default_naming_the_objects(opensim_dir):
    with pytest.raises(SpecError, match=r"TRIlongglen.*approximate"):
        mjcf_document(arm26(opensim_dir))


def test_arm26_approximate_loads_and_agrees_with_carpus(opensim_dir):
    pytest.importorskip("mujoco")
    spec = arm26(opensim_dir)
    with pytest.warns(MJCFWarning, match=r"TRIlong: WrapEllipsoid TRIlonghh; BIClong: WrapEllipsoid BIClonghh"):
        xml = mjcf_document(spec, osim_wraps="approximate")
    model = carpus.compile(spec)
    lo, hi = model.coordinate_range[:, 0], model.coordinate_range[:, 1]
    poses = lo + (hi - lo) * np.random.default_rng(5).random((200, model.n_dof))
    lengths, _ = mujoco_path_geometry(xml, model, poses)
    gap = np.max(np.abs(lengths - carpus.length(model, poses)), axis=0)
    got = dict(zip(model.muscle_names, gap, strict=True))
    assert got["BICshort"] <= 3e-15  # measured 2.8e-16
    assert got["TRIlat"] <= 2e-5 and got["TRImed"] <= 2e-5  # measured 2.1e-6
    assert got["BRA"] <= 2e-4  # measured 2.3e-5
    assert got["TRIlong"] <= 0.05 and got["BIClong"] <= 0.05  # ellipsoids left out: 10 and 16 mm
    # the TRI cylinder is really in use: without it the triceps would be straight
    assert b'<geom geom="TRI"/>' in xml and b'sidesite="TRIlongglen_side"' in xml


def test_osim_wraps_choice_is_checked(opensim_dir):
    with pytest.raises(SpecError, match="osim_wraps must be"):
        mjcf_document(arm26(opensim_dir), osim_wraps="drop")  # type: ignore[arg-type]


@pytest.mark.parametrize(("choice", "suffix"), [("first", "_flex"), ("_flex", "_flex"), ("_ext", "_ext")])
def test_monsabert_one_cylinder_per_piece_is_with_cylinders(choice, suffix):
    """cylinders="first" on monsabert2018 is the C_flex model MuJoCo reproduces to 1e-12 m."""
    pytest.importorskip("mujoco")
    spec = model_spec("monsabert2018")
    assert one_cylinder_per_piece(spec, choice) == with_cylinders(spec, suffix)
    model = carpus.compile(with_cylinders(spec, suffix))
    poses = np.deg2rad([[0.0, 0.0], [40.0, 10.0], [-60.0, -15.0], [65.0, 20.0]])
    lengths, arms = mujoco_path_geometry(mjcf_document(spec, cylinders=choice), model, poses)
    g = carpus.path_geometry(model, poses)
    assert np.max(np.abs(lengths - g.length)) <= 1e-12
    assert np.max(np.abs(arms - g.moment_arms)) <= 1e-12


def test_a_suffix_matching_nothing_names_the_candidates():
    with pytest.raises(SpecError, match=r"FCU.*'_nope' matches 0 of the candidates \['FCU_flex', 'FCU_ext'\]"):
        mjcf_document(model_spec("monsabert2018"), cylinders="_nope")
