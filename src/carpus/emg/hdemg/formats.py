"""HD-EMG files: generic arrays with a JSON sidecar, and OT Bioelettronica ``.otb+``.

Generic arrays
--------------
``<name>.npy``, ``<name>.csv`` (numbers only, an optional header line) or
``<name>.mat`` (the 2-D variable named in the sidecar, or the only one), shape
(n_samples, n_channels) in volts — (n_channels, n_samples) is transposed when the
sidecar says ``"orientation": "channels_by_samples"`` or the shape is unambiguous.
The sidecar ``<name>.json``::

    {"format": "carpus.hdemg/1", "sample_rate_hz": 2048, "units": "V", "t0_s": 0.0,
     "grids": [{"name": "CST_FLE", "layout": "GR08MM1305"},
               {"name": "CST_EXT", "layout": {"name": "custom", "n_rows": 2, ...}}]}

``layout`` is a known name (:data:`~carpus.emg.hdemg.layout.LAYOUTS`) or a full
description (:meth:`GridLayout.to_dict`). ``units`` may be ``"V"``, ``"mV"`` or ``"uV"``.

OT Bioelettronica ``.otb+``
---------------------------
A tar archive (OT Bioelettronica, "OTB+ file structure"; the layout followed by the
vendor's MATLAB ``OpenOTBplus.m`` and by MNE-Python's ``read_raw_otb``) holding

* ``<acq>.sig``: the samples, little-endian signed integers of ``ad_bits`` bits
  (16 or 24), interleaved: sample-major, ``DeviceTotalChannels`` per sample;
* ``<acq>.xml``: root ``<Device SampleFrequency= DeviceTotalChannels= ad_bits= Name=>``
  with ``<Channels><Adapter ID= Gain= ChannelStartIndex=><Channel Index= ID= .../>``;
  a channel's ID names its grid (e.g. ``GR08MM1305``);
* ``patient.xml`` and others (ignored).

Conversion to volts, per device (OT Bioelettronica's conversion script for OTB+
files, ``OpenOTBplus.m``; the rule quoted in carpus issue 19):
``v = raw · range / 2^ad_bits / gain_adapter`` with the ADC input ``range``
(:data:`OTB_ADC_RANGE`) 5 V for QUATTROCENTO, QUATTRO and DUE, 3.3 V for DUE+ and
QUATTRO+, 4.8 V for SESSANTAQUATTRO and MUOVI, and the **adapter** gain only (the
vendor's script gives mV, the same times 1000). Another device is refused unless
``adc_range`` is given. Departure: carpus before issue 19 used 3.3 V for every device
and multiplied the adapter gain by the channels' gains (off by up to 1.5x).
Each adapter whose channels are a known grid becomes one grid; auxiliary, quaternion,
buffer, ramp and load-cell channels are skipped.
"""

from __future__ import annotations

import io
import math
import re
import tarfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from carpus.errors import CarpusError, FileFormatError
from carpus.io import atomic_path, write_json

from carpus.emg.hdemg.layout import LAYOUTS, GridLayout, HDEMGRecording, grid_layout

__all__ = ["read_hdemg", "write_hdemg", "read_otb_plus", "sidecar_of", "OTB_ADC_RANGE",
           "otb_adc_range"]

_UNITS = {"v": 1.0, "mv": 1e-3, "uv": 1e-6, "µv": 1e-6}
_NON_DATA = ("quaternion", "buffer", "ramp", "loadcell", "aux")
#: V, ADC input range per OT Bioelettronica device (the ``<Device Name=>`` of the .xml),
#: from the vendor's OTB+ conversion script (module docstring).
OTB_ADC_RANGE: dict[str, float] = {
    "QUATTROCENTO": 5.0, "QUATTRO": 5.0, "DUE": 5.0,
    "DUE+": 3.3, "QUATTRO+": 3.3,
    "SESSANTAQUATTRO": 4.8, "MUOVI": 4.8,
}


def otb_adc_range(device: str) -> float:
    """The ADC range (V) of an OT device name (case and spaces ignored); raises if unknown."""
    key = "".join(str(device).split()).upper()
    if key not in OTB_ADC_RANGE:
        raise FileFormatError(f"unknown OT Bioelettronica device {device!r}: its ADC range is "
                              f"not known (known: {', '.join(OTB_ADC_RANGE)}); pass adc_range= "
                              "in volts")
    return OTB_ADC_RANGE[key]


def sidecar_of(path: str | Path) -> Path:
    """The JSON sidecar of a data file: same stem, ``.json``."""
    return Path(path).with_suffix(".json")


def _layouts(grids: object, where: Path) -> tuple[tuple[str, ...], tuple[GridLayout, ...]]:
    if not isinstance(grids, list) or not grids:
        raise FileFormatError(f"{where}: 'grids' must be a non-empty list of "
                              "{\"name\": ..., \"layout\": ...}")
    names, lays = [], []
    for i, g in enumerate(grids):
        if not isinstance(g, Mapping) or "layout" not in g:
            raise FileFormatError(f"{where}: grids[{i}] needs a 'layout'")
        lay = g["layout"]
        try:
            lays.append(GridLayout.from_dict(lay) if isinstance(lay, Mapping)
                        else grid_layout(str(lay)))
        except CarpusError as exc:
            raise FileFormatError(f"{where}: grids[{i}]: {exc}") from None
        names.append(str(g.get("name", f"grid{i + 1}")))
    return tuple(names), tuple(lays)


def _load_array(path: Path, variable: str | None) -> np.ndarray:
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            return np.load(path, allow_pickle=False)
        if suffix == ".csv":
            lines = path.read_text(encoding="utf-8").splitlines()
            lines = [ln for ln in lines if ln.strip() and not ln.startswith("#")]
            if lines and re.search(r"[A-DF-Za-df-z_]", lines[0]):
                lines = lines[1:]
            return np.array([[float(v) for v in ln.split(",")] for ln in lines])
        if suffix == ".mat":
            from scipy.io import loadmat

            mat = loadmat(path)
            arrays = {k: v for k, v in mat.items() if not k.startswith("__")
                      and isinstance(v, np.ndarray) and v.ndim == 2 and v.size > 1
                      and np.issubdtype(v.dtype, np.number)}
            if variable is not None:
                if variable not in arrays:
                    raise FileFormatError(f"{path}: no 2-D variable {variable!r}; found "
                                          f"{', '.join(arrays) or 'none'}")
                return arrays[variable]
            if len(arrays) != 1:
                raise FileFormatError(f"{path}: {len(arrays)} 2-D variables "
                                      f"({', '.join(arrays)}); name one with 'variable' "
                                      "in the sidecar")
            return next(iter(arrays.values()))
    except FileFormatError:
        raise                       # already names the file (FileFormatError is a ValueError)
    except (OSError, ValueError) as exc:
        raise FileFormatError(f"{path}: cannot read HD-EMG data ({exc})") from None
    raise FileFormatError(f"{path}: unsupported HD-EMG file type {suffix!r}; use .npy, .csv, "
                          ".mat (with a .json sidecar) or .otb+")


def read_hdemg(path: str | Path) -> HDEMGRecording:
    """Read an HD-EMG recording (``.otb+``, an OTBioLab+ ``.mat`` export, or
    ``.npy``/``.csv``/``.mat`` + sidecar).

    A ``.mat`` without a sidecar is read as an OTBioLab+ export
    (:func:`carpus.emg.hdemg.otb_mat.read_otb_mat`) when it holds ``Data`` and
    ``Description``.

    Raises
    ------
    FileFormatError
        Missing sidecar, unknown grid layout, channel count not matching the layout,
        unreadable file.
    """
    p = Path(path)
    if p.name.lower().endswith(".otb+"):
        return read_otb_plus(p)
    if not p.is_file():
        raise FileFormatError(f"{p}: no such file")
    side = sidecar_of(p)
    if p.suffix.lower() == ".mat" and not side.is_file():
        from carpus.emg.hdemg.otb_mat import is_otb_mat, read_otb_mat

        if is_otb_mat(p):
            return read_otb_mat(p).recording
    if not side.is_file():
        raise FileFormatError(f"{p}: no sidecar {side.name} giving sample_rate_hz and grids "
                              "(or an OTBioLab+ export with 'Data' and 'Description')")
    from carpus.io.validate import HDEMGSidecar, check_numeric_array, load_json, validated

    meta = load_json(side, "sidecar")  # UTF-8, strict JSON, then the declared schema
    validated(HDEMGSidecar, meta, side)
    fs = float(meta["sample_rate_hz"])
    names, lays = _layouts(meta.get("grids"), side)
    unit = str(meta.get("units", "V")).lower()
    if unit not in _UNITS:
        raise FileFormatError(f"{side}: units {meta.get('units')!r}; use V, mV or uV")
    x = check_numeric_array(_load_array(p, meta.get("variable")), p)
    n_ch = sum(lay.n_channels for lay in lays)
    if x.ndim != 2:
        raise FileFormatError(f"{p}: expected a 2-D array; got shape {x.shape}")
    if meta.get("orientation") == "channels_by_samples" or (x.shape[1] != n_ch
                                                              and x.shape[0] == n_ch):
        x = x.T
    if x.shape[1] != n_ch:
        raise FileFormatError(
            f"{p}: {x.shape[1]} channels, but the grid layout(s) "
            f"{', '.join(lay.name for lay in lays)} have {n_ch}; unknown or wrong grid layout")
    try:
        return HDEMGRecording(data=x * _UNITS[unit], sample_rate=fs, grids=names, layouts=lays,
                              t0=float(meta.get("t0_s", 0.0)), meta={"file": str(p)})
    except CarpusError as exc:
        raise FileFormatError(f"{p}: {exc}") from None


def write_hdemg(recording: HDEMGRecording, path: str | Path) -> list[Path]:
    """Write ``recording`` as ``.npy`` (or ``.csv``) plus its JSON sidecar (atomic)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".npy", ".csv"):
        raise CarpusError(f"{p}: write HD-EMG as .npy or .csv")
    with atomic_path(p) as tmp:
        if suffix == ".npy":
            with open(tmp, "wb") as fh:
                np.save(fh, recording.data, allow_pickle=False)
        else:
            buf = io.StringIO()
            np.savetxt(buf, recording.data, delimiter=",", fmt="%.9g")
            tmp.write_text(buf.getvalue(), encoding="utf-8")
    side = write_json({"format": "carpus.hdemg/1", "sample_rate_hz": recording.sample_rate,
                       "units": "V", "t0_s": recording.t0,
                       "orientation": "samples_by_channels",
                       "grids": [{"name": g, "layout": lay.name if LAYOUTS.get(lay.name) == lay
                                  else lay.to_dict()}
                                 for g, lay in zip(recording.grids, recording.layouts,
                                                   strict=True)]},
                      sidecar_of(p))
    return [p, side]


def _decode(raw: bytes, bits: int, n_chan: int, where: Path) -> np.ndarray:
    width = bits // 8
    if bits not in (16, 24) :
        raise FileFormatError(f"{where}: ad_bits = {bits}; only 16- and 24-bit data are supported")
    n, extra = divmod(len(raw), width * n_chan)
    if extra:
        raise FileFormatError(f"{where}: {len(raw)} bytes is not a whole number of "
                              f"{n_chan}-channel {bits}-bit samples (truncated file?)")
    if bits == 16:
        return np.frombuffer(raw, dtype="<i2").reshape(n, n_chan).astype(np.float64)
    b = np.frombuffer(raw, dtype=np.uint8).reshape(-1, 3).astype(np.int32)
    v = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
    v = np.where(v >= 1 << 23, v - (1 << 24), v)
    return v.reshape(n, n_chan).astype(np.float64)


def read_otb_plus(path: str | Path, *, grids: Sequence[str] | None = None,
                  adc_range: float | None = None) -> HDEMGRecording:
    """Read an OT Bioelettronica ``.otb+`` archive (see the module docstring).

    Parameters
    ----------
    path : the archive.
    grids : names for the grids found, in adapter order (default ``grid1``, ...).
    adc_range : V, the ADC input range; default from the device name
        (:data:`OTB_ADC_RANGE`).
    """
    p = Path(path)
    try:
        with tarfile.open(p, "r") as tar:
            names = tar.getnames()
            sigs = sorted(n for n in names if n.lower().endswith(".sig"))
            if not sigs:
                raise FileFormatError(f"{p}: no .sig data in the .otb+ archive")
            if len(sigs) > 1:
                raise FileFormatError(f"{p}: {len(sigs)} .sig files ({', '.join(sigs)}); "
                                      "only single-acquisition .otb+ files are supported")
            xml_name = sigs[0][:-4] + ".xml"
            if xml_name not in names:
                raise FileFormatError(f"{p}: no {xml_name} describing {sigs[0]}")
            raw = tar.extractfile(sigs[0]).read()  # type: ignore[union-attr]
            root = ET.fromstring(tar.extractfile(xml_name).read())  # type: ignore[union-attr]
    except (tarfile.TarError, OSError) as exc:
        raise FileFormatError(f"{p}: not a readable .otb+ (tar) archive ({exc})") from None
    except ET.ParseError as exc:
        raise FileFormatError(f"{p}: invalid XML metadata ({exc})") from None
    if root.tag != "Device":
        raise FileFormatError(f"{p}: metadata root is <{root.tag}>, expected <Device>")
    try:
        fs = float(root.attrib["SampleFrequency"])
        n_chan = int(root.attrib["DeviceTotalChannels"])
        bits = int(root.attrib["ad_bits"])
    except (KeyError, ValueError) as exc:
        raise FileFormatError(f"{p}: <Device> attribute missing or invalid ({exc})") from None
    if n_chan < 1:
        raise FileFormatError(f"{p}: <Device> DeviceTotalChannels={n_chan}; need at least 1")
    if not (math.isfinite(fs) and 100.0 <= fs <= 1e6):
        raise FileFormatError(f"{p}: <Device> SampleFrequency={fs!r}; need a rate in "
                              "[100, 1e6] Hz")
    data = _decode(raw, bits, n_chan, p)
    if adc_range is None:
        try:
            v_range = otb_adc_range(root.get("Name", ""))
        except FileFormatError as exc:
            raise FileFormatError(f"{p}: {exc}") from None
    else:
        v_range = float(adc_range)
        if not (math.isfinite(v_range) and v_range > 0):
            raise CarpusError(f"adc_range must be a positive voltage; got {adc_range!r}")
    columns: list[np.ndarray] = []
    layouts: list[GridLayout] = []
    for adapter in root.iter("Adapter"):
        try:
            a_gain = float(adapter.get("Gain", "1"))
            start = int(adapter.get("ChannelStartIndex", "0"))
        except ValueError as exc:
            raise FileFormatError(f"{p}: adapter {adapter.get('ID')!r}: {exc}") from None
        chans = list(adapter.iter("Channel"))
        if not chans:
            continue
        ids = {str(c.get("ID", "")) for c in chans}
        if all(any(i.lower().startswith(k) for k in _NON_DATA) for i in ids):
            continue
        if len(ids) != 1:
            raise FileFormatError(f"{p}: adapter {adapter.get('ID')!r} mixes channel IDs {sorted(ids)}")
        layout_id = ids.pop()
        if layout_id.upper() not in LAYOUTS:
            raise FileFormatError(f"{p}: unknown grid layout {layout_id!r} on adapter "
                                  f"{adapter.get('ID')!r}; known: {', '.join(LAYOUTS)}")
        lay = LAYOUTS[layout_id.upper()]
        idx = np.array([start + int(c.get("Index", k)) for k, c in enumerate(chans)])
        gains = np.full(len(chans), a_gain)         # the adapter gain only (vendor's rule)
        if idx.size != lay.n_channels:
            raise FileFormatError(f"{p}: adapter {adapter.get('ID')!r} has {idx.size} channels "
                                  f"but a {lay.name} grid has {lay.n_channels}")
        if idx.max() >= n_chan or not np.all(gains > 0) or not np.all(np.isfinite(gains)):
            raise FileFormatError(f"{p}: adapter {adapter.get('ID')!r}: channel index or gain "
                                  "out of range")
        columns.append(data[:, np.sort(idx)] * (v_range / 2 ** bits)
                       / gains[np.argsort(idx)])
        layouts.append(lay)
    if not layouts:
        raise FileFormatError(f"{p}: no electrode grid found among the adapters")
    names = tuple(grids) if grids else tuple(f"grid{i + 1}" for i in range(len(layouts)))
    if len(names) != len(layouts):
        raise CarpusError(f"{p}: {len(layouts)} grids found but {len(names)} names given")
    if not math.isfinite(fs) or fs <= 0:
        raise FileFormatError(f"{p}: SampleFrequency {fs!r} is invalid")
    return HDEMGRecording(data=np.concatenate(columns, axis=1), sample_rate=fs, grids=names,
                          layouts=tuple(layouts),
                          meta={"file": str(p), "device": root.get("Name", ""), "ad_bits": bits,
                                "adc_range_V": v_range})
