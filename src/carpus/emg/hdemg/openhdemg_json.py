"""openhdemg's JSON ``emgfile``: read and write, so decompositions move between the tools.

openhdemg (Valli et al. 2024, J. Electromyogr. Kinesiol.; ``openhdemg.library.openfiles``
``save_json_emgfile`` / ``emg_from_json``, versions ≥ 0.1.0) stores one grid's
decomposition as a **gzip-compressed JSON object** whose values are themselves JSON
*strings*:

========================  ==================================================================
key                       content (decoded)
========================  ==================================================================
``SOURCE``                ``"DEMUSE"``, ``"OTB"``, ``"CUSTOMCSV"``, ``"DELSYS"`` or ``"OPENHDEMG"``
``FILENAME``              str
``RAW_SIGNAL``            table (n_samples × n_channels), the EMG as the source gave it
                          (µV for OTBioLab+ exports, the unit openhdemg's sample file uses)
``REF_SIGNAL``            table (n_samples × 1), force/torque (% MVC in openhdemg's examples)
``ACCURACY``              table (n_units × 1), SIL per unit
``IPTS``                  table (n_samples × n_units), the sources
``MUPULSES``              list of lists of int, discharge samples per unit (0-based)
``FSAMP``, ``IED``        float, Hz and mm
``EMG_LENGTH``            int, n_samples;  ``NUMBER_OF_MUS``: int
``BINARY_MUS_FIRING``     table (n_samples × n_units) of 0/1
``EXTRAS``                table (free content)
========================  ==================================================================

A *table* is a pandas DataFrame written with ``to_json(orient="split")``:
``{"columns": [...], "index": [...], "data": [[row], ...]}``. carpus reads and writes
that layout itself (no pandas needed). Refsig-only files (``"OTB_REFSIG"``, ...) are
refused with a message: they hold no EMG.

Departures: carpus writes ``SOURCE = "CUSTOMCSV"`` (a full emgfile from a tool other
than the named ones), the EMG in µV, ``EXTRAS`` with carpus's PNR per unit; the grid
layout is not part of openhdemg's format, so the reader takes it as a parameter
(default: the 64-channel OT grid of the IED, ``GR08MM1305`` or ``GR04MM1305``).
"""

from __future__ import annotations

import gzip
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from carpus.emg.neural import MotorUnitDischarges
from carpus.errors import CarpusError, FileFormatError
from carpus.io import atomic_path

from carpus.emg.hdemg.layout import GridLayout, HDEMGRecording, grid_layout

__all__ = ["OpenHDEMGFile", "read_openhdemg", "write_openhdemg"]

FloatArray = NDArray[np.float64]

_FULL = ("DEMUSE", "OTB", "CUSTOMCSV", "DELSYS", "OPENHDEMG")
_REFSIG = ("OTB_REFSIG", "CUSTOMCSV_REFSIG", "DELSYS_REFSIG")


@dataclass(frozen=True, slots=True, kw_only=True)
class OpenHDEMGFile:
    """The content of an openhdemg JSON ``emgfile``.

    Attributes
    ----------
    recording : the EMG (V), one grid.
    discharges : one group (the grid's name), discharge times, s.
    sources : (n_units, n_samples) the units' sources (IPTS), a.u.
    sil : (n_units,) the ACCURACY column (SIL as the source tool computed it).
    ref_signal : (n_samples,) the REF_SIGNAL, or None when it is empty.
    source : the ``SOURCE`` string.  ied_mm : inter-electrode distance, mm.
    """

    recording: HDEMGRecording
    discharges: MotorUnitDischarges
    sources: FloatArray
    sil: FloatArray
    ref_signal: FloatArray | None = None
    source: str = ""
    ied_mm: float = math.nan
    extras: dict = field(default_factory=dict)


def _table(values: NDArray | None, columns: Sequence | None = None) -> str:
    if values is None:
        return json.dumps({"columns": [], "index": [], "data": []})
    a = np.asarray(values)
    if a.ndim == 1:
        a = a[:, None]
    cols = list(range(a.shape[1])) if columns is None else list(columns)
    data = a.tolist()
    return json.dumps({"columns": cols, "index": list(range(a.shape[0])), "data": data},
                      allow_nan=False)


def _read_table(text: object, key: str, where: Path) -> NDArray:
    try:
        d = json.loads(text) if isinstance(text, str) else text
        if not isinstance(d, dict):
            raise ValueError("not a split-oriented table")
        data = d.get("data", [])
        index = d.get("index", list(range(len(data))))
        if not data:
            return np.zeros((0, len(d.get("columns", []))))
        a = np.array(data, dtype=np.float64)
        if a.ndim == 1:
            a = a[:, None]
        order = np.argsort(np.asarray(index, dtype=np.int64), kind="stable")
        return a[order]
    except (TypeError, ValueError) as exc:
        raise FileFormatError(f"{where}: {key} is not a pandas 'split' table ({exc})") from None


def _scalar(doc: dict, key: str, where: Path) -> object:
    if key not in doc:
        raise FileFormatError(f"{where}: no {key!r} (not an openhdemg emgfile?)")
    v = doc[key]
    try:
        return json.loads(v) if isinstance(v, str) else v
    except ValueError as exc:
        raise FileFormatError(f"{where}: {key} is not JSON ({exc})") from None


def read_openhdemg(path: str | Path, *, grid: str = "grid1",
                   layout: str | GridLayout | None = None, units: str = "uV"
                   ) -> OpenHDEMGFile:
    """Read an openhdemg JSON emgfile (gzip; plain JSON accepted too).

    Parameters
    ----------
    path : the ``.json`` file.
    grid : the grid's (and discharge group's) name.
    layout : the electrode layout (default: the 64-channel OT grid of the file's IED).
    units : the unit of RAW_SIGNAL, ``"uV"`` [DEFAULT, openhdemg's OTB files], ``"mV"`` or ``"V"``.

    Raises
    ------
    FileFormatError
        Not gzip/JSON, a refsig-only file, missing keys, tables of inconsistent size.
    """
    p = Path(path)
    scale = {"uv": 1e-6, "µv": 1e-6, "mv": 1e-3, "v": 1.0}.get(units.lower())
    if scale is None:
        raise CarpusError(f"units must be uV, mV or V; got {units!r}")
    if not p.is_file():
        raise FileFormatError(f"{p}: no such file")
    try:
        raw = p.read_bytes()
        text = gzip.decompress(raw).decode("utf-8") if raw[:2] == b"\x1f\x8b" else raw.decode("utf-8")
        doc = json.loads(text)
    except (OSError, EOFError, gzip.BadGzipFile, UnicodeDecodeError, ValueError) as exc:
        raise FileFormatError(f"{p}: not an openhdemg JSON file ({exc})") from None
    if not isinstance(doc, dict):
        raise FileFormatError(f"{p}: an openhdemg emgfile is a JSON object (openhdemg < 0.1 "
                              "wrote a list; re-save it with a current openhdemg)")
    source = str(_scalar(doc, "SOURCE", p))
    if source in _REFSIG:
        raise FileFormatError(f"{p}: SOURCE {source!r} holds only a reference signal, no EMG")
    if source not in _FULL:
        raise FileFormatError(f"{p}: unknown SOURCE {source!r}; expected one of {', '.join(_FULL)}")
    fs = float(_scalar(doc, "FSAMP", p))  # type: ignore[arg-type]
    ied = float(_scalar(doc, "IED", p))  # type: ignore[arg-type]
    n = int(_scalar(doc, "EMG_LENGTH", p))  # type: ignore[call-overload]
    emg = _read_table(doc.get("RAW_SIGNAL"), "RAW_SIGNAL", p)
    if emg.shape[0] != n:
        raise FileFormatError(f"{p}: RAW_SIGNAL has {emg.shape[0]} samples, EMG_LENGTH says {n}")
    if isinstance(layout, GridLayout):
        lay = layout
    elif layout is not None:
        lay = grid_layout(layout)
    else:
        lay = grid_layout("GR04MM1305" if ied == 4 else "GR08MM1305")
    try:
        rec = HDEMGRecording(data=emg * scale, sample_rate=fs, grids=(grid,), layouts=(lay,),
                             meta={"file": str(p), "format": "openhdemg JSON", "source": source})
    except CarpusError as exc:
        raise FileFormatError(f"{p}: {exc} (pass layout=...)") from None
    pulses = _scalar(doc, "MUPULSES", p)
    if not isinstance(pulses, list):
        raise FileFormatError(f"{p}: MUPULSES must be a list of lists of samples")
    trains = []
    for j, k in enumerate(pulses):
        a = np.asarray(k, dtype=np.float64).ravel()
        if a.size and (not np.all(np.isfinite(a)) or a.min() < 0 or a.max() >= n):
            raise FileFormatError(f"{p}: MUPULSES[{j}] has samples outside 0..{n - 1}")
        trains.append(np.sort(a) / fs)
    ipts = _read_table(doc.get("IPTS", '{"data": []}'), "IPTS", p)
    acc = _read_table(doc.get("ACCURACY", '{"data": []}'), "ACCURACY", p)
    ref = _read_table(doc.get("REF_SIGNAL", '{"data": []}'), "REF_SIGNAL", p)
    return OpenHDEMGFile(
        recording=rec, discharges=MotorUnitDischarges(units={grid: tuple(trains)}),
        sources=ipts.T.copy() if ipts.size else np.zeros((0, n)),
        sil=acc[:, 0].copy() if acc.size else np.full(len(trains), np.nan),
        ref_signal=ref[:, 0].copy() if ref.size else None, source=source, ied_mm=ied)


def write_openhdemg(path: str | Path, recording: HDEMGRecording, decomposition: object, *,
                    grid: str | None = None, ref_signal: NDArray | None = None,
                    compresslevel: int = 4) -> Path:
    """Write one grid of a carpus decomposition as an openhdemg JSON emgfile (atomic).

    Parameters
    ----------
    path : the ``.json`` file (gzip-compressed, as openhdemg writes it).
    recording : the decomposed recording (V; written in µV).
    decomposition : a :class:`~carpus.emg.hdemg.decompose.DecompositionResult` of it.
    grid : the grid to write (default: the only one).
    ref_signal : (n_samples,) force/torque (default: zeros, openhdemg needs a column).
    compresslevel : gzip level (4, openhdemg's default).
    """
    from carpus.emg.hdemg.decompose import DecompositionResult

    if not isinstance(decomposition, DecompositionResult):
        raise CarpusError("write_openhdemg needs a DecompositionResult")
    names = recording.grids
    if grid is None:
        if len(names) != 1:
            raise CarpusError(f"the recording has {len(names)} grids ({', '.join(names)}); "
                              "name one with grid=")
        grid = names[0]
    x = recording.grid_data(grid)
    n = x.shape[0]
    if decomposition.n_samples != n:
        raise CarpusError(f"the decomposition has {decomposition.n_samples} samples, the "
                          f"recording {n}")
    units = decomposition.grid_units(grid)
    k = [np.asarray(u.samples, dtype=np.int64) for u in units]
    ipts = np.stack([u.source.astype(np.float64) for u in units], axis=1) if units \
        else np.zeros((n, 0))
    binary = np.zeros((n, len(units)), dtype=np.int64)
    for j, kk in enumerate(k):
        binary[kk, j] = 1
    ref = np.zeros(n) if ref_signal is None else np.asarray(ref_signal, dtype=np.float64).ravel()
    if ref.size != n or not np.all(np.isfinite(ref)):
        raise CarpusError(f"ref_signal must be {n} finite samples; got {ref.size}")
    lay = recording.layout(grid)
    doc = {
        "SOURCE": json.dumps("CUSTOMCSV"),
        "FILENAME": json.dumps(Path(path).name),
        "RAW_SIGNAL": _table(x * 1e6),
        "REF_SIGNAL": _table(ref),
        "ACCURACY": _table(np.array([u.sil for u in units], dtype=np.float64)[:, None]
                           if units else np.zeros((0, 1))),
        "IPTS": _table(ipts),
        "MUPULSES": json.dumps([kk.tolist() for kk in k]),
        "FSAMP": json.dumps(float(recording.sample_rate)),
        "IED": json.dumps(float(lay.ied * 1e3)),
        "EMG_LENGTH": json.dumps(int(n)),
        "NUMBER_OF_MUS": json.dumps(len(units)),
        "BINARY_MUS_FIRING": _table(binary),
        "EXTRAS": _table(np.array([[u.pnr if math.isfinite(u.pnr) else 0.0] for u in units])
                         if units else None, ["carpus_pnr_db"]),
    }
    p = Path(path)
    with atomic_path(p) as tmp, gzip.open(tmp, "wt", encoding="utf-8",
                                          compresslevel=compresslevel) as fh:
        json.dump(doc, fh)
    return p
