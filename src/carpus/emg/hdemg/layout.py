"""Electrode-grid layouts and the multichannel recording record.

A grid is a rectangular array of electrodes (rows along the muscle fibres, columns
across them) with an inter-electrode distance (IED). The OT Bioelettronica
``GR08MM1305`` grid used in the stroke paper has 13 rows × 5 columns at 8 mm with
one corner electrode missing: 64 channels.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from carpus.errors import CarpusError, unknown

__all__ = ["GridLayout", "HDEMGRecording", "LAYOUTS", "as_recording", "grid_layout"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True, kw_only=True)
class GridLayout:
    """An electrode grid.

    Attributes
    ----------
    name : layout name, e.g. ``"GR08MM1305"``.
    n_rows, n_cols : grid size; rows run along the fibres (x), columns across (y).
    ied : m, inter-electrode distance.
    electrodes : (n_channels, 2) int, (row, col) of each channel in channel order.
    """

    name: str
    n_rows: int
    n_cols: int
    ied: float
    electrodes: IntArray

    def __post_init__(self) -> None:
        e = np.asarray(self.electrodes, dtype=np.int64).reshape(-1, 2)
        if not (math.isfinite(self.ied) and self.ied > 0):
            raise CarpusError(f"GridLayout {self.name!r}: ied must be > 0 m; got {self.ied!r}")
        if e.size == 0 or np.any(e < 0) or np.any(e[:, 0] >= self.n_rows) \
                or np.any(e[:, 1] >= self.n_cols):
            raise CarpusError(f"GridLayout {self.name!r}: electrode (row, col) outside the "
                              f"{self.n_rows}x{self.n_cols} grid")
        if len({tuple(r) for r in e}) != e.shape[0]:
            raise CarpusError(f"GridLayout {self.name!r}: repeated electrode position")
        e.setflags(write=False)
        object.__setattr__(self, "electrodes", e)

    @property
    def n_channels(self) -> int:
        """Number of electrodes."""
        return int(self.electrodes.shape[0])

    def positions(self) -> FloatArray:
        """(n_channels, 2) m: x along the fibres (row · IED), y across (col · IED)."""
        return self.electrodes.astype(np.float64) * self.ied

    def to_dict(self) -> dict:
        """JSON-ready description (the sidecar's ``layout`` entry)."""
        return {"name": self.name, "n_rows": self.n_rows, "n_cols": self.n_cols,
                "ied_m": self.ied, "electrodes": self.electrodes.tolist()}

    @classmethod
    def from_dict(cls, d: Mapping) -> GridLayout:
        """Inverse of :meth:`to_dict`; a bare ``name`` selects a known layout."""
        if set(d) == {"name"} or "electrodes" not in d:
            return grid_layout(str(d.get("name", "")))
        try:
            return cls(name=str(d["name"]), n_rows=int(d["n_rows"]), n_cols=int(d["n_cols"]),
                       ied=float(d["ied_m"]), electrodes=np.asarray(d["electrodes"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise CarpusError(f"invalid grid layout {dict(d)!r}: {exc}") from None


def _rect(name: str, rows: int, cols: int, ied: float, missing: tuple[tuple[int, int], ...] = ()
          ) -> GridLayout:
    e = [(r, c) for c in range(cols) for r in range(rows) if (r, c) not in missing]
    return GridLayout(name=name, n_rows=rows, n_cols=cols, ied=ied, electrodes=np.array(e))


#: Known OT Bioelettronica grids ([DEFAULT] channel order: column by column, rows down).
LAYOUTS: dict[str, GridLayout] = {
    "GR08MM1305": _rect("GR08MM1305", 13, 5, 8e-3, ((0, 0),)),
    "GR04MM1305": _rect("GR04MM1305", 13, 5, 4e-3, ((0, 0),)),
    "GR10MM0808": _rect("GR10MM0808", 8, 8, 10e-3),
    "GR10MM0804": _rect("GR10MM0804", 8, 4, 10e-3),
}


def grid_layout(name: str) -> GridLayout:
    """A known layout by name (case-insensitive); unknown names raise a listing error."""
    key = str(name).upper()
    if key not in LAYOUTS:
        raise unknown("grid layout", name, LAYOUTS)
    return LAYOUTS[key]


@dataclass(frozen=True, slots=True, kw_only=True)
class HDEMGRecording:
    """A multichannel surface-EMG recording from one or more grids.

    Attributes
    ----------
    data : (n_samples, n_channels) V, float64, read-only; channels of grid g are
        ``data[:, channel_slice(g)]``, grids in order.
    sample_rate : Hz.
    grids : grid names (e.g. the CST group each grid covers: ``"CST_FLE"``).
    layouts : one :class:`GridLayout` per grid.
    """

    data: FloatArray
    sample_rate: float
    grids: tuple[str, ...]
    layouts: tuple[GridLayout, ...]
    t0: float = 0.0
    meta: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        x = np.array(self.data, dtype=np.float64, copy=True)
        if x.ndim != 2:
            raise CarpusError(f"HD-EMG data must be 2-D (samples, channels); got shape {x.shape}")
        fs = float(self.sample_rate)
        if not (math.isfinite(fs) and fs > 0):
            raise CarpusError(f"sample_rate must be finite and > 0 Hz; got {self.sample_rate!r}")
        if len(self.grids) != len(self.layouts) or not self.grids:
            raise CarpusError("HDEMGRecording: need one layout per grid (and at least one grid)")
        if len(set(self.grids)) != len(self.grids):
            raise CarpusError(f"HDEMGRecording: repeated grid name in {self.grids}")
        n = sum(lay.n_channels for lay in self.layouts)
        if n != x.shape[1]:
            raise CarpusError(
                f"HD-EMG data has {x.shape[1]} channels but the layouts "
                f"({', '.join(f'{g}: {lay.name}' for g, lay in zip(self.grids, self.layouts))}) "
                f"have {n}; the grid layout does not match the data")
        x.setflags(write=False)
        object.__setattr__(self, "data", x)
        object.__setattr__(self, "sample_rate", fs)
        object.__setattr__(self, "grids", tuple(str(g) for g in self.grids))
        object.__setattr__(self, "layouts", tuple(self.layouts))

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.data.shape[0])

    @property
    def n_channels(self) -> int:
        """Number of channels over all grids."""
        return int(self.data.shape[1])

    @property
    def duration(self) -> float:
        """s."""
        return self.n_samples / self.sample_rate

    def channel_slice(self, grid: str) -> slice:
        """Columns of ``data`` belonging to ``grid``."""
        if grid not in self.grids:
            raise unknown("grid", grid, self.grids)
        start = 0
        for g, lay in zip(self.grids, self.layouts, strict=True):
            if g == grid:
                return slice(start, start + lay.n_channels)
            start += lay.n_channels
        raise AssertionError  # pragma: no cover

    def grid_data(self, grid: str) -> FloatArray:
        """(n_samples, n_channels_of_grid) V."""
        return self.data[:, self.channel_slice(grid)]

    def layout(self, grid: str) -> GridLayout:
        """The layout of ``grid``."""
        if grid not in self.grids:
            raise unknown("grid", grid, self.grids)
        return self.layouts[self.grids.index(grid)]

    def time(self) -> FloatArray:
        """(n_samples,) s."""
        return self.t0 + np.arange(self.n_samples) / self.sample_rate


def as_recording(data: ArrayLike, sample_rate: float, layout: str | GridLayout = "GR08MM1305",
                 grids: tuple[str, ...] | None = None) -> HDEMGRecording:
    """Wrap a (n_samples, n_channels) array; ``n_channels`` must be a multiple of the layout's."""
    lay = layout if isinstance(layout, GridLayout) else grid_layout(layout)
    x = np.asarray(data, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] % lay.n_channels:
        raise CarpusError(f"data of shape {x.shape} does not fit the {lay.name} layout "
                          f"({lay.n_channels} channels per grid)")
    n = x.shape[1] // lay.n_channels
    names = grids or tuple(f"grid{i + 1}" for i in range(n))
    return HDEMGRecording(data=x, sample_rate=sample_rate, grids=tuple(names),
                          layouts=(lay,) * len(names))
