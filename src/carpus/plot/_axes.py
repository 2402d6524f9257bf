"""The one rule of every ``plot`` method: draw on the axes given, or on a new figure."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["figure_and_axes"]


def figure_and_axes(axes: Any, nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float],
                    **subplots: Any) -> tuple[Figure, Any]:
    """The figure of ``axes`` and ``axes``; or, for ``axes=None``, a new figure.

    Parameters
    ----------
    axes : matplotlib Axes (``nrows * ncols == 1``), a sequence of ``nrows * ncols`` of
        them, or None
        Where the caller draws.
    nrows, ncols : int
        The grid of a new figure.
    figsize : (2,) inches
        The size of a new figure.
    **subplots
        Further arguments of :func:`matplotlib.pyplot.subplots` for a new figure
        (``sharex``, ``gridspec_kw``, ...); its layout is always ``constrained``.

    Returns
    -------
    (Figure, axes)
        For ``axes=None``, what :func:`matplotlib.pyplot.subplots` returns: one Axes
        for a 1 x 1 grid, else an array of them.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        return plt.subplots(nrows, ncols, figsize=figsize, constrained_layout=True, **subplots)
    return (axes.figure if nrows * ncols == 1 else axes[0].figure), axes
