"""The plot defects issue 16 lists, each checked on the drawn figure: static-opt titles,
JRF angles and limits, no solver-noise jitter, infeasible markers in the legend; tremor
legends beside the data, "µs", an onset spike that does not set the acceleration scale;
MUAP titles that fit and amplitude/time scale bars."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pytest

import carpus
from carpus.emg.hdemg.layout import grid_layout
from carpus.plot.hdemg import MUAPDisplay
from carpus.plot.static_opt import FORCE_RESOLUTION_N, StaticOptimizationDisplay
from carpus.plot.tremor import ONSET_S, TremorDisplay


@pytest.fixture(scope="module")
def static_result():
    from carpus.dynamics.gravity import gravity_vector
    from carpus.dynamics.motion import sine_motion
    from carpus.optimization import (
        JointReactionLimits,
        StaticOptimizationProblem,
        static_optimization,
    )

    model = carpus.load_model("monsabert2018")
    motion = sine_motion(model, rate=25.0) if "rate" in sine_motion.__code__.co_varnames else sine_motion(model)
    problem = StaticOptimizationProblem(model=model, motion=motion, gravity=gravity_vector(model, "palm-down"),
                                        jrf=JointReactionLimits.monsabert2018())
    return static_optimization(problem), problem, np.rad2deg(motion.q[:, 0])


def _inside(fig, artist) -> bool:
    fig.canvas.draw()
    box, page = artist.get_window_extent(), fig.bbox
    return box.x0 >= page.x0 - 1 and box.x1 <= page.x1 + 1 and box.y0 >= page.y0 - 1 and box.y1 <= page.y1 + 1


def test_static_opt_title_jrf_panel_rounding_and_infeasible_legend(static_result):
    result, problem, angle = static_result
    noisy = result.forces + 3e-10 * np.sin(np.arange(result.forces.size)).reshape(result.forces.shape)
    status = result.status.copy()
    status[[3, 4]] = status[0] + 1  # two frames not solved
    shown = dataclasses.replace(result, forces=noisy, status=status)
    fig = StaticOptimizationDisplay(shown, angle, title="palm-down, JRF limits on",
                                    jrf_limits=problem.jrf).plot()
    axes = fig.axes
    assert len(axes) == 4 and "palm-down, JRF limits on" in axes[0].get_title()
    # the forces are drawn without the solver's 1e-10 N noise
    for line in axes[1].get_lines() + axes[2].get_lines():
        y = np.asarray(line.get_ydata(), dtype=float)
        assert np.allclose(y / FORCE_RESOLUTION_N, np.round(y / FORCE_RESOLUTION_N), atol=1e-6)
    for ax in axes[1:3]:
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert any("infeasible" in t for t in labels), labels
    # the JRF panel: alpha and beta in degrees with the paper's limits as lines
    ys = sorted({round(float(ln.get_ydata()[0]), 6) for ln in axes[3].get_lines()
                 if len(set(np.round(ln.get_ydata(), 9))) == 1 and len(ln.get_ydata()) == 2})
    limits = sorted(round(float(np.rad2deg(v)), 6) for v in (*problem.jrf.alpha, *problem.jrf.beta)
                    if np.isfinite(v))
    assert ys == limits, (ys, limits)
    plt.close(fig)


def _trajectory():
    t = np.arange(0.0, 1.0, 1e-3)
    acc = np.stack([300 * np.sin(2 * np.pi * 5 * t), 200 * np.cos(2 * np.pi * 5 * t), 0 * t], axis=1)
    acc[:10] += 5e4  # the onset spike of the first pulse
    pw = np.stack([300e-6 * (np.sin(2 * np.pi * 5 * t) > 0), 400e-6 * (np.sin(2 * np.pi * 5 * t) < 0)], axis=1)
    return SimpleNamespace(time=t, angles=np.deg2rad(np.stack([10 * np.sin(2 * np.pi * 5 * t)] * 3, axis=1)),
                           accelerations=np.deg2rad(acc), pulse_width=pw, muscle_names=("ECRB", "FCU"),
                           coordinate_names=("flexion", "deviation", "pro_sup"))


def test_tremor_units_legends_and_onset_spike():
    display = TremorDisplay(_trajectory())
    fig = display.plot_angles()
    assert fig.axes[0].get_ylabel() == "PW (µs)"
    fig.canvas.draw()
    for ax in fig.axes:
        legend = ax.get_legend()
        assert legend.get_window_extent().x0 >= ax.get_window_extent().x1  # beside, not over, the data
        assert _inside(fig, legend)
    plt.close(fig)
    fig = display.plot_acceleration()
    lo, hi = fig.axes[0].get_ylim()
    assert hi < 1000 and lo > -1000  # set by the 300 deg/s^2 oscillation, not the 5e4 spike
    assert "clipped" in fig.axes[0].get_title() and ONSET_S == 0.05
    plt.close(fig)


def test_muap_title_fits_and_has_scale_bars():
    layout = grid_layout("GR08MM1305")
    muap = np.zeros((65, layout.n_channels))
    muap[30:35] = 80e-6
    unit = SimpleNamespace(muap=muap, grid="CST_FLE_long_grid_name")
    fig = MUAPDisplay(unit=unit, layout=layout, sample_rate=2048.0).plot()  # type: ignore[arg-type]
    ax = fig.axes[0]
    assert "\n" in ax.get_title() and _inside(fig, ax.title)
    texts = [t.get_text() for t in ax.texts]
    assert "80 µV" in texts and "32 ms" in texts, texts
    plt.close(fig)
