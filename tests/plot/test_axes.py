"""``figure_and_axes``, the axes rule of every display's ``plot``: the given axes and their
figure, or what ``plt.subplots(..., constrained_layout=True)`` makes."""

from __future__ import annotations

import matplotlib.pyplot as plt  # the Agg backend: tests/conftest.py
from matplotlib.layout_engine import ConstrainedLayoutEngine

from carpus.plot._axes import figure_and_axes


def test_new_figure_is_what_subplots_makes():
    fig, axes = figure_and_axes(None, 2, 1, figsize=(7, 6), sharex=True,
                                gridspec_kw={"height_ratios": [1, 2]})
    ref, ref_axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True, constrained_layout=True,
                                 gridspec_kw={"height_ratios": [1, 2]})
    try:
        assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)
        assert tuple(fig.get_size_inches()) == tuple(ref.get_size_inches()) == (7.0, 6.0)
        assert axes.shape == ref_axes.shape == (2,)
        assert axes[1].get_shared_x_axes().joined(axes[0], axes[1])
        heights = [a.get_subplotspec().get_gridspec().get_height_ratios() for a in (axes[0], ref_axes[0])]
        assert heights[0] == heights[1] == [1, 2]
        one_fig, one = figure_and_axes(None, figsize=(4, 3))
        assert one.figure is one_fig and tuple(one_fig.get_size_inches()) == (4.0, 3.0)
    finally:
        plt.close("all")


def test_given_axes_are_drawn_on():
    fig, axes = plt.subplots(3, 1)
    try:
        assert figure_and_axes(list(axes), 3, 1, figsize=(1, 1)) == (fig, list(axes))
        assert figure_and_axes(axes[2], figsize=(1, 1)) == (fig, axes[2])
        assert len(plt.get_fignums()) == 1  # nothing new was made
    finally:
        plt.close("all")
