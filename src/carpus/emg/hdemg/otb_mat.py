"""OTBioLab+ ``.mat`` exports: EMG grids, auxiliary signals and OTB's own decomposition.

OTBioLab+ (OT Bioelettronica; versions 1.5.3–1.5.9 checked by openhdemg's
``emg_from_otb``) exports a recording as a MATLAB file holding

* ``Data``: a 1 × 1 cell with an ``(n_samples, n_columns)`` float matrix (one column per
  exported signal), or that matrix itself;
* ``Description``: an ``(n_columns, 1)`` cell of strings naming each column;
* ``SamplingFrequency`` (Hz) and ``Time`` (a cell with the ``(n_samples, 1)`` time
  column, s; the export keeps the recording's clock, so it need not start at 0).

The column descriptions follow the pattern::

    <muscle> - <adapter> (Channel a->b) - <GRID> (<k>)[uV]          EMG channel k of a grid
    [<i> - <j> - ]Decomposition of <muscle> - ... - <GRID> (<u>)[a.u]  binary discharge train
    [<j> - ]Source for decomposition of <muscle> - ... (<u>)[a.u]     the unit's source (IPT)
    acquired data[ %(MVC)]                                          the force / torque
    performed path[...]                                             the sub-sampled target

Columns are classified **by their description**, not by position: an EMG column
names a known grid layout (:data:`~carpus.emg.hdemg.layout.LAYOUTS`) and carries a
voltage unit (``[uV]``, ``[mV]``, ``[V]``); a grid is the set of EMG columns sharing
the text before ``(<k>)``; channels are ordered by ``k``. The reference decomposition
of a grid is every "Decomposition of" column whose text names that grid, read as
discharge samples (the non-zero rows). The other columns (force, target, sources)
are kept as auxiliary signals under their description.

Alignment of the reference: OTBioLab+ writes the binary trains ``ext_factor`` samples
after their sources; openhdemg (``emg_from_otb``, ``ext_factor = 8`` by default)
shifts them back by that many samples. :func:`read_otb_mat` does the same with
``reference_shift`` (8 [DEFAULT, openhdemg's]); the RoA of :mod:`carpus.emg.hdemg.accuracy`
searches a constant lag anyway, so the shift changes only the reported lag.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from carpus.emg.neural import MotorUnitDischarges
from carpus.errors import CarpusError, FileFormatError

from carpus.emg.hdemg.layout import LAYOUTS, HDEMGRecording

__all__ = ["OTBExport", "read_otb_mat", "is_otb_mat"]

FloatArray = NDArray[np.float64]

_VOLT = {"uv": 1e-6, "µv": 1e-6, "mv": 1e-3, "v": 1.0}
_EMG = re.compile(r"^(?P<grid>.*?\b(?P<layout>[A-Z]{2}\d{2}MM\d{4})\b.*?)\s*\((?P<k>\d+)\)\s*"
                  r"\[(?P<unit>[uµmμ]?V)\]\s*$", re.IGNORECASE)
_DEC = re.compile(r"^(?:[\d\s-]*?)\bDecomposition of\s+(?P<grid>.*?)\s*\((?P<u>\d+)\)\s*"
                  r"\[[^\]]*\]\s*$", re.IGNORECASE)
_SRC = re.compile(r"^(?:[\d\s-]*?)\bSource for decomposition of\s+(?P<grid>.*?)\s*"
                  r"\((?P<u>\d+)\)\s*\[[^\]]*\]\s*$", re.IGNORECASE)


@dataclass(frozen=True, slots=True, kw_only=True)
class OTBExport:
    """The content of an OTBioLab+ ``.mat`` export.

    Attributes
    ----------
    recording : the EMG grids (V), ``t0`` from the export's ``Time`` column.
    reference : OTB's decomposition, one group per grid (discharge times, s, on the
        recording's clock), shifted by ``reference_shift`` samples.
    reference_sources : grid → tuple of (n_samples,) sources (a.u.) of those units, in
        the same order (empty when the export has none).
    auxiliary : description → (n_samples,) signal (e.g. ``"acquired data[ %(MVC)]"``).
    descriptions : every column's description, in file order.
    reference_shift : samples the binary trains were moved earlier.
    """

    recording: HDEMGRecording
    reference: MotorUnitDischarges
    reference_sources: Mapping[str, tuple[FloatArray, ...]] = field(default_factory=dict)
    auxiliary: Mapping[str, FloatArray] = field(default_factory=dict)
    descriptions: tuple[str, ...] = ()
    reference_shift: int = 8

    @property
    def force(self) -> FloatArray | None:
        """(n_samples,) the "acquired data" column (force/torque, unit as exported), or None."""
        for k, v in self.auxiliary.items():
            if k.lower().startswith("acquired data"):
                return v
        return None


def _strings(cell: object) -> list[str]:
    out = []
    for item in np.asarray(cell, dtype=object).ravel():
        a = np.asarray(item).ravel()
        out.append(str(a[0]) if a.size else "")
    return out


def _matrix(data: object, where: Path) -> NDArray:
    a = np.asarray(data)
    while a.dtype == object and a.size == 1:
        a = np.asarray(a.ravel()[0])
    if a.dtype == object or a.ndim != 2 or not np.issubdtype(a.dtype, np.number):
        raise FileFormatError(f"{where}: 'Data' is not a numeric 2-D matrix (or a 1x1 cell "
                              "holding one)")
    return a


def is_otb_mat(path: str | Path) -> bool:
    """True if ``path`` is a MATLAB file with ``Data`` and ``Description`` variables."""
    try:
        from scipy.io import whosmat

        names = {n for n, _, _ in whosmat(str(path))}
    except (OSError, ValueError, NotImplementedError):
        return False
    return {"Data", "Description"} <= names


def _grid_name(prefix: str) -> str:
    first = prefix.split(" - ")[0].strip()
    return first or prefix.strip()


def read_otb_mat(path: str | Path, *, grids: Sequence[str] | None = None,
                 reference_shift: int = 8) -> OTBExport:
    """Read an OTBioLab+ ``.mat`` export (see the module docstring).

    Parameters
    ----------
    path : the ``.mat`` file.
    grids : names for the grids found, in file order (default: the muscle named in the
        description, e.g. ``"Vastus Lateralis"``; the full prefix if two grids share it).
    reference_shift : samples subtracted from OTB's binary discharge trains (8, openhdemg's
        ``ext_factor``; 0 keeps them as written).

    Raises
    ------
    FileFormatError
        Not an OTBioLab+ export (no ``Data``/``Description``), column count not matching
        the descriptions, no EMG grid, a grid whose channel count differs from its layout.
    """
    from scipy.io import loadmat

    p = Path(path)
    if not p.is_file():
        raise FileFormatError(f"{p}: no such file")
    if int(reference_shift) != reference_shift or reference_shift < 0:
        raise CarpusError(f"reference_shift must be a non-negative integer; got {reference_shift!r}")
    try:
        mat = loadmat(p)
    except (OSError, ValueError, NotImplementedError) as exc:
        raise FileFormatError(f"{p}: cannot read the MATLAB file ({exc})") from None
    if "Data" not in mat or "Description" not in mat:
        raise FileFormatError(f"{p}: not an OTBioLab+ export (needs the variables 'Data' and "
                              f"'Description'; found {', '.join(k for k in mat if not k.startswith('__'))})")
    x = _matrix(mat["Data"], p)
    desc = _strings(mat["Description"])
    if x.shape[1] != len(desc) and x.shape[0] == len(desc):
        x = x.T
    if x.shape[1] != len(desc):
        raise FileFormatError(f"{p}: 'Data' has {x.shape[1]} columns but 'Description' names "
                              f"{len(desc)}")
    try:
        fs = float(np.asarray(mat.get("SamplingFrequency")).ravel()[0])
    except (IndexError, TypeError, ValueError):
        raise FileFormatError(f"{p}: needs a numeric 'SamplingFrequency'") from None
    if not (math.isfinite(fs) and fs > 0):
        raise FileFormatError(f"{p}: SamplingFrequency {fs!r} is invalid")
    t0 = 0.0
    if "Time" in mat:
        try:
            tcol = _matrix(mat["Time"], p).ravel()
            if tcol.size == x.shape[0] and np.isfinite(tcol[0]):
                t0 = float(tcol[0])
        except FileFormatError:
            pass
    emg: dict[str, list[tuple[int, int, float]]] = {}
    layouts: dict[str, str] = {}
    decs: list[tuple[str, int, int]] = []
    srcs: list[tuple[str, int, int]] = []
    aux: dict[str, FloatArray] = {}
    for j, d in enumerate(desc):
        m = _DEC.match(d)
        if m:
            decs.append((m["grid"], int(m["u"]), j))
            continue
        m = _SRC.match(d)
        if m:
            srcs.append((m["grid"], int(m["u"]), j))
            aux[d] = np.asarray(x[:, j], dtype=np.float64)
            continue
        m = _EMG.match(d)
        if m and m["layout"].upper() in LAYOUTS:
            key = m["grid"].strip()
            emg.setdefault(key, []).append((int(m["k"]), j, _VOLT[m["unit"].lower().replace("μ", "u")]))
            layouts[key] = m["layout"].upper()
            continue
        aux[d] = np.asarray(x[:, j], dtype=np.float64)
    if not emg:
        raise FileFormatError(f"{p}: no EMG column names a known grid layout "
                              f"({', '.join(LAYOUTS)}) with a voltage unit, e.g. "
                              "'Muscle - ... - GR08MM1305 (1)[uV]'")
    prefixes = list(emg)
    short = [_grid_name(k) for k in prefixes]
    default = short if len(set(short)) == len(short) else prefixes
    names = tuple(grids) if grids else tuple(default)
    if len(names) != len(prefixes):
        raise CarpusError(f"{p}: {len(prefixes)} grid(s) found ({', '.join(prefixes)}) but "
                          f"{len(names)} name(s) given")
    cols, lays = [], []
    for key in prefixes:
        ch = sorted(emg[key])
        lay = LAYOUTS[layouts[key]]
        if len(ch) != lay.n_channels or [c[0] for c in ch] != list(range(1, len(ch) + 1)):
            raise FileFormatError(f"{p}: grid {key!r} has channels "
                                  f"{[c[0] for c in ch][:5]}... ({len(ch)}); a {lay.name} grid has "
                                  f"channels 1..{lay.n_channels}")
        cols.append(np.stack([x[:, j].astype(np.float64) * s for _, j, s in ch], axis=1))
        lays.append(lay)
    try:
        rec = HDEMGRecording(data=np.concatenate(cols, axis=1), sample_rate=fs, grids=names,
                             layouts=tuple(lays), t0=t0,
                             meta={"file": str(p), "format": "OTBioLab+ .mat"})
    except CarpusError as exc:
        raise FileFormatError(f"{p}: {exc}") from None

    def owner(text: str) -> int:
        hits = [i for i, k in enumerate(prefixes) if k in text or text in k]
        if len(hits) == 1:
            return hits[0]
        if len(prefixes) == 1:
            return 0
        raise FileFormatError(f"{p}: cannot tell which grid the column {text!r} belongs to")

    n = x.shape[0]
    ref: dict[str, list[FloatArray]] = {g: [] for g in names}
    ref_src: dict[str, list[FloatArray]] = {g: [] for g in names}
    for text, _, j in decs:
        col = np.asarray(x[:, j], dtype=np.float64)
        if not np.all(np.isfinite(col)):
            raise FileFormatError(f"{p}: column {desc[j]!r} has non-finite values")
        k = np.flatnonzero(col > 0) - int(reference_shift)
        k = k[(k >= 0) & (k < n)]
        ref[names[owner(text)]].append(t0 + k / fs)
    for text, _, j in srcs:
        ref_src[names[owner(text)]].append(np.asarray(x[:, j], dtype=np.float64))
    return OTBExport(recording=rec,
                     reference=MotorUnitDischarges(units={g: tuple(v) for g, v in ref.items()}),
                     reference_sources={g: tuple(v) for g, v in ref_src.items()},
                     auxiliary=aux, descriptions=tuple(desc),
                     reference_shift=int(reference_shift))
