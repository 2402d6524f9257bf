"""Export the Monsabert 2018 wrist as an OpenSim model, read it back, compare the geometry.

The paper's rule ("the more constraining of two cylinders wins") has no OpenSim
counterpart; ``wrap_rule="opensim"`` is the same model computed with OpenSim's wrap rules,
which is what the exported file gives in OpenSim (and in carpus, read back).

Run: ``python examples/opensim_export.py`` (prints the differences in mm).
"""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

import numpy as np

import carpus


def main() -> dict[str, float]:
    q = np.deg2rad(np.stack(np.meshgrid(np.arange(-70, 71, 10), [-20, 0, 20], indexing="ij"), -1))
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "monsabert2018.osim"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", carpus.io.osim_write.OsimExportWarning)
            carpus.write_osim(carpus.model_spec("monsabert2018"), path)
        back = carpus.compile(carpus.read_osim(path))
    rule = carpus.load_model("monsabert2018", wrap_rule="opensim")
    paper = carpus.load_model("monsabert2018")
    lengths = {name: carpus.length(m, q) for name, m in (("file", back), ("opensim", rule), ("paper", paper))}
    gaps = {"file_vs_opensim_rule_mm": float(np.max(np.abs(lengths["file"] - lengths["opensim"]))) * 1e3,
            "file_vs_paper_rule_mm": float(np.max(np.abs(lengths["file"] - lengths["paper"]))) * 1e3}
    for k, v in gaps.items():
        print(f"largest length difference, {k.removesuffix('_mm').replace('_', ' ')}: {v:.3g} mm")
    return gaps


if __name__ == "__main__":
    main()
