"""The model viewer draws the model's own geometry: drawn paths have the model's lengths,
tangent points and arcs lie on their cylinders, joint axes are the axes the segments turn
about (finite differences), and the HTML is self-contained with the frames it promises."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import carpus
from carpus.errors import CarpusError
from carpus.geometry.kinematics import kinematics, point_positions
from carpus.plot.viewer import (
    MAX_GRID_FRAMES,
    model_figure,
    model_png,
    model_scene,
    write_model_html,
)


def _polyline_length(p):
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _poses(model, n, seed=0):
    lo, hi = np.asarray(model.coordinate_range).T
    return lo + (hi - lo) * np.random.default_rng(seed).random((n, model.n_dof))


def _worst_length_gap(model, poses, skip=()):
    worst, arcs = 0.0, 0
    for q in poses:
        scene = model_scene(model, q)
        lengths = carpus.length(model, q)
        for mg in scene.muscles:
            if mg.name in skip:
                continue
            arcs += len(mg.arcs)
            worst = max(worst, abs(_polyline_length(mg.path) - lengths[model.muscle_index[mg.name]]))
    return worst, arcs


def test_drawn_paths_have_the_model_lengths_monsabert(monsabert):
    # The helices are sampled with 24 points: measured worst gap 3.9e-5 m over 30 poses
    # (185 arcs; 5e-7 m with 200 points, so it is the chords' shortfall).
    worst, arcs = _worst_length_gap(monsabert, _poses(monsabert, 30))
    assert arcs > 100
    assert worst < 4e-4


def test_drawn_paths_have_the_model_lengths_osim(opensim_dir):
    wrist = carpus.load_model(str(opensim_dir / "wrist.osim"))
    worst, _ = _worst_length_gap(wrist, _poses(wrist, 5))
    assert worst < 1e-12  # via points only: measured 1.7e-16 m
    arm = carpus.load_model(str(opensim_dir / "arm26.osim"))
    # Single OpenSim wraps (cylinder or ellipsoid): measured 1e-6 m over 30 poses. TRIlong
    # crosses three wrap objects; its ellipsoid arc is drawn as a great circle of the
    # normalised surface, up to 4.6 mm shorter than OpenSim's wrap (docs/viewer.md).
    worst, arcs = _worst_length_gap(arm, _poses(arm, 15), skip=("TRIlong",))
    assert arcs > 15 and worst < 2e-5


def test_contact_arcs_lie_on_their_cylinders(monsabert):
    from carpus.geometry.paths import wrap_states

    q = np.deg2rad([50.0, 10.0])
    scene = model_scene(monsabert, q)
    (ws,) = wrap_states(monsabert, q)
    on = np.flatnonzero(ws.result.active)
    assert len(on) >= 3
    arcs = [a for mg in scene.muscles for a in mg.arcs]
    assert len(arcs) == len(on)
    for arc, k in zip(arcs, on, strict=True):
        a = ws.axis[k] / np.linalg.norm(ws.axis[k])
        rel = arc - ws.centre[k]
        radial = np.linalg.norm(rel - np.outer(rel @ a, a), axis=1)
        np.testing.assert_allclose(radial, ws.radius[k], rtol=1e-9)
        np.testing.assert_allclose(arc[0], ws.result.tangent_in[k], atol=1e-12)
        np.testing.assert_allclose(arc[-1], ws.result.tangent_out[k], atol=1e-12)


def test_joint_axes_are_the_axes_the_hand_turns_about(monsabert):
    """A hand point's velocity per unit q_j (central differences) is a_j x (x - c_j)."""
    q = np.deg2rad([25.0, -10.0])
    scene = model_scene(monsabert, q)
    hand = monsabert.segment_index["hand"]
    local = np.array([[0.01, -0.06, 0.02]])
    seg = np.array([hand])
    h = 1e-6
    for k in np.flatnonzero(monsabert.hinge_segment == hand):
        j = int(monsabert.hinge_coordinate[k])
        dq = np.zeros(2)
        dq[j] = h
        xp = point_positions(kinematics(monsabert, q + dq), seg, local)[0]
        xm = point_positions(kinematics(monsabert, q - dq), seg, local)[0]
        x = point_positions(kinematics(monsabert, q), seg, local)[0]
        v = (xp - xm) / (2 * h)
        a, c = scene.hinge_axis[k], scene.hinge_point[k]
        np.testing.assert_allclose(np.linalg.norm(a), 1.0, atol=1e-12)
        np.testing.assert_allclose(v, np.cross(a, x - c), atol=1e-8)  # measured ~1e-11


def test_html_is_offline_and_holds_the_slider_grid(monsabert, tmp_path):
    path = write_model_html(monsabert, tmp_path / "m.html", color_by="moment-arm", steps=4)
    html = path.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=[\"']https?:", html)  # no network at view time
    assert "plotly.js" in html or "Plotly" in html
    assert "var state = [" in html  # 2 DoF: the sliders combine over a grid
    fig = model_figure(monsabert, steps=5)
    assert len(fig.layout.sliders) == 2
    n = len(fig.layout.sliders[0].steps)
    assert len(fig.frames) == n * n <= MAX_GRID_FRAMES
    names = {f.name for f in fig.frames}
    assert all(f"g{i}_{j}" in names for i in range(n) for j in range(n))
    traces = [t.name for t in fig.data]
    for want in ("segments", "joint axes", "contact arcs", "conditional points (active)", "FCU"):
        assert want in traces
    assert sum(t.type == "mesh3d" for t in fig.data) == len(monsabert.wrap_cylinder_names)
    assert json.loads(fig.to_json())  # the figure serialises (plotly's own JSON)


def test_many_coordinates_get_one_slider_each_and_motion_plays(opensim_dir):
    wrist = carpus.load_model(str(opensim_dir / "wrist.osim"))
    fig = model_figure(wrist, steps=3)
    assert len(fig.layout.sliders) == wrist.n_dof and len(fig.frames) == 3 * wrist.n_dof
    t = np.linspace(0, 1, 7)
    q = np.tile(wrist.coordinate_default, (7, 1))
    q[:, wrist.coordinate("flexion")] = np.deg2rad(np.linspace(-40, 40, 7))
    play = model_figure(wrist, motion=(t, q))
    assert len(play.frames) == 7 and play.layout.updatemenus[0].buttons[0].label == "play"
    # the hand moves between the first and the last frame
    x0 = np.array(play.frames[0].data[0].x, dtype=float)
    x1 = np.array(play.frames[-1].data[0].x, dtype=float)
    assert np.nanmax(np.abs(x0 - x1)) > 1e-3


def test_force_colours_and_png(monsabert, tmp_path):
    t = np.linspace(0, 1, 5)
    f = np.outer(t, np.arange(1, 8) * 10.0)
    fig = model_figure(monsabert, force=(t, f), sliders=False)
    assert "peak force" in fig.layout.title.text
    assert any(getattr(tr.marker, "showscale", False) for tr in fig.data if tr.type == "scatter3d")
    out = model_png(monsabert, tmp_path / "m.png", np.deg2rad([40.0, 0.0]), force=f.max(0))
    assert (tmp_path / "m.png").stat().st_size > 10_000 and out is not None


def test_yao2012_surrogate_paths_still_show_segments_and_axes():
    yao = carpus.load_model("yao2012")
    scene = model_scene(yao)
    assert scene.muscles == () and scene.hinge_axis.shape == (3, 3)
    fig = model_figure(yao, steps=3)
    assert len(fig.layout.sliders) == 3 and len(fig.frames) == 27


def test_bad_input_is_a_named_error(monsabert):
    with pytest.raises(CarpusError, match="color_by 'speed'"):
        model_figure(monsabert, color_by="speed")
    with pytest.raises(CarpusError, match="needs forces"):
        model_figure(monsabert, color_by="force")
    with pytest.raises(CarpusError):
        model_scene(monsabert, np.zeros((2, 2)))
