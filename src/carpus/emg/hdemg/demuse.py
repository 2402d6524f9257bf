"""DEMUSE and MUedit ``.mat`` decompositions, read as discharge times.

* **DEMUSE** (Holobar's tool; the layout openhdemg's ``emg_from_demuse`` reads):
  ``MUPulses`` a 1 × n_units cell of discharge samples (1-based, MATLAB), ``fsamp`` Hz,
  optionally ``IPTs`` (n_units × n_samples pulse trains), ``IED`` (mm), ``SIG`` and
  ``ref_signal``.
* **MUedit** (Avrillon et al. 2024, J. Electromyogr. Kinesiol.): a struct ``signal`` with
  ``fsamp`` and ``Dischargetimes`` (an n_grids × n_units cell of 1-based samples); when the
  file holds the edited result ``edition.Distimeclean`` (same layout) that is used instead.

Both give :class:`~carpus.emg.MotorUnitDischarges` (times in s from the first sample,
``(sample − 1) / fs``), one group per grid (``grid1``, ... unless named), to score
carpus's decomposition against (``carpus hdemg score --truth file.mat``) or to drive the
EMG-driven model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from carpus.emg.neural import MotorUnitDischarges
from carpus.errors import CarpusError, FileFormatError

__all__ = ["read_decomposition_mat"]


def _trains(cell: object, where: Path, what: str) -> list[np.ndarray]:
    a = np.asarray(cell, dtype=object) if not isinstance(cell, np.ndarray) else cell
    if a.dtype != object:
        a = np.array([a], dtype=object)
    out = []
    for j, item in enumerate(a.ravel()):
        k = np.asarray(item, dtype=np.float64).ravel()
        if k.size and (not np.all(np.isfinite(k)) or k.min() < 1 or np.any(k != np.round(k))):
            raise FileFormatError(f"{where}: {what}[{j}] is not a list of 1-based sample "
                                  "indices")
        out.append(np.sort(k))
    return out


def _field(struct: object, name: str) -> object | None:
    s = np.asarray(struct)
    if s.dtype.names is None or name not in s.dtype.names:
        return None
    v = s[name]
    while isinstance(v, np.ndarray) and v.dtype == object and v.size == 1:
        v = v.ravel()[0]
    while isinstance(v, np.ndarray) and v.dtype.names is None and v.dtype != object \
            and v.size == 1 and name == "fsamp":
        return float(v.ravel()[0])
    return v


def read_decomposition_mat(path: str | Path, *, grids: Sequence[str] | None = None
                           ) -> MotorUnitDischarges:
    """Discharge times of a DEMUSE or MUedit ``.mat`` decomposition (module docstring).

    Raises
    ------
    FileFormatError
        Neither layout, no sampling frequency, sample indices that are not 1-based integers.
    """
    from scipy.io import loadmat

    p = Path(path)
    if not p.is_file():
        raise FileFormatError(f"{p}: no such file")
    try:
        mat = loadmat(p)
    except (OSError, ValueError, NotImplementedError) as exc:
        raise FileFormatError(f"{p}: cannot read the MATLAB file ({exc})") from None
    per_grid: list[list[np.ndarray]]
    if "MUPulses" in mat:
        try:
            fs = float(np.asarray(mat["fsamp"]).ravel()[0])
        except (KeyError, IndexError, TypeError, ValueError):
            raise FileFormatError(f"{p}: DEMUSE file without a numeric 'fsamp'") from None
        per_grid = [_trains(mat["MUPulses"], p, "MUPulses")]
    elif "signal" in mat:
        sig = mat["signal"]
        fs_v = _field(sig, "fsamp")
        try:
            fs = float(np.asarray(fs_v).ravel()[0])
        except (IndexError, TypeError, ValueError):
            raise FileFormatError(f"{p}: MUedit 'signal' without a numeric 'fsamp'") from None
        dis = _field(mat["edition"], "Distimeclean") if "edition" in mat else None
        if dis is None:
            dis = _field(sig, "Dischargetimes")
        if dis is None:
            raise FileFormatError(f"{p}: MUedit 'signal' has no 'Dischargetimes'")
        d = np.asarray(dis, dtype=object)
        d = d.reshape(1, -1) if d.ndim < 2 else d
        per_grid = [_trains(d[i], p, f"Dischargetimes[{i}]") for i in range(d.shape[0])]
    else:
        raise FileFormatError(f"{p}: neither a DEMUSE ('MUPulses', 'fsamp') nor a MUedit "
                              "('signal.Dischargetimes') decomposition")
    if not (math.isfinite(fs) and fs > 0):
        raise FileFormatError(f"{p}: sampling frequency {fs!r} is invalid")
    names = tuple(grids) if grids else tuple(f"grid{i + 1}" for i in range(len(per_grid)))
    if len(names) != len(per_grid):
        raise CarpusError(f"{p}: {len(per_grid)} grid(s) but {len(names)} name(s) given")
    return MotorUnitDischarges(units={g: tuple((k - 1.0) / fs for k in trains if k.size)
                                      for g, trains in zip(names, per_grid, strict=True)})
