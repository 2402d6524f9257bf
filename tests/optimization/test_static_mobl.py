"""``carpus static-opt`` on MoBL-ARMS 4.1 (Saul et al. 2015): the wrist's two coordinates
balanced by its 50 muscles, with a joint-reaction limit at the radiocarpal joint.

The JRF limit: the reaction on the subtree distal to the radiocarpal joint
(``proximal_row``, carrying the hand), its angles in the ``radius`` frame, whose y axis
runs along the forearm (MoBL-ARMS's bone frames, OpenSim's convention), with the
default limits of Monsabert et al. 2018 (alpha -30..60 deg in the x-y plane, beta -85..30
deg in the z-y plane).

The independent truth: at a held pose the muscles hold gravity alone, so
``sum_i F_i r_ij = dV/dq_j`` about flexion and deviation, with ``V`` OpenSim 4.6's
potential energy (its central difference, the couplers evaluated as OpenSim evaluates
them) and ``r`` OpenSim's ``computeMomentArm``, except for FPL and APL about flexion,
whose moving points follow it: there OpenSim's formula skips their sliding (0.4 to 0.75
cm off), and ``r`` is OpenSim's central difference of the length. Measured: the moments
within 1.8e-6 N m of OpenSim's gravity moments (0.044 and 0.168 N m); with
``computeMomentArm`` for FPL and APL too they would be 0.019 N m off.
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from carpus.cli import main
from carpus.io import read_table, table_from_arrays, write_table

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from opensim_couplers import coupler_table, set_coupled

POSE_DEG = {"elv_angle": 30.0, "shoulder_elv": 20.0, "shoulder_rot": 0.0, "elbow_flexion": 90.0,
            "pro_sup": 0.0, "deviation": 5.0, "flexion": 25.0}


def _follows(osim, muscle, coordinate: str) -> bool:
    """Whether a MovingPathPoint of ``muscle`` follows ``coordinate``."""
    pps = osim.GeometryPath.safeDownCast(muscle.getGeometryPath()).getPathPointSet()
    for i in range(pps.getSize()):
        mp = osim.MovingPathPoint.safeDownCast(pps.get(i))
        if mp is not None and mp.getXCoordinate().getName() == coordinate:
            return True
    return False


@pytest.fixture(scope="module")
def mobl_run(opensim_dir, tmp_path_factory):
    path = opensim_dir / "MOBL_ARMS_41.osim"
    if not path.exists():
        pytest.skip(f"{path} not present")
    tmp = tmp_path_factory.mktemp("so_mobl")
    t = np.linspace(0.0, 0.04, 5)  # a held pose: no acceleration
    table = table_from_arrays(t, {k: np.full_like(t, v) for k, v in POSE_DEG.items()}, in_degrees=True)
    mot = write_table(table, tmp / "hold.mot")
    out = tmp / "so"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(["static-opt", "--model", str(path), "--motion", str(mot),
                     "--coordinates", "flexion,deviation", "--jrf-segment", "proximal_row",
                     "--jrf-frame", "radius", "-o", str(out)])
    assert code == 0
    return path, out


def test_static_opt_on_mobl_writes_forces_and_a_wrist_jrf(mobl_run):
    _, out = mobl_run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 5 and summary["infeasible_frames"] == 0
    assert summary["balance"] == "generalized" and summary["objective"] == "activation"
    assert summary["jrf_limits"]["segment"] == "proximal_row"
    assert summary["jrf_limits"]["frame_segment"] == "radius"
    assert summary["max_equality_residual_Nm"] < 1e-6
    assert len(summary["muscles"]) == 50
    jrf = read_table(out / "jrf.sto")
    alpha = jrf.data[:, jrf.labels.index("alpha_deg")]
    beta = jrf.data[:, jrf.labels.index("beta_deg")]
    assert np.all(np.isfinite(alpha)) and np.all((alpha >= -30 - 1e-6) & (alpha <= 60 + 1e-6))
    assert np.all((beta >= -85 - 1e-6) & (beta <= 30 + 1e-6))
    assert (out / "forces.png").stat().st_size > 10_000


def test_static_opt_on_mobl_holds_opensims_gravity_with_opensims_moment_arms(mobl_run):
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("error")
    path, out = mobl_run
    forces = read_table(out / "forces.sto")
    om = osim.Model(str(path))
    state = om.initSystem()
    cs, ms = om.getCoordinateSet(), om.getMuscles()
    couplers = coupler_table(osim, om)
    values = {k: np.deg2rad(v) for k, v in POSE_DEG.items()}

    def pose(v):
        for n, x in v.items():
            cs.get(n).setValue(state, float(x), False)
        set_coupled(osim, cs, state, couplers, dict(v))
        om.realizePosition(state)

    h = 1e-6
    for coordinate in ("flexion", "deviation"):
        pe = []
        for s in (1, -1):
            pose({**values, coordinate: values[coordinate] + s * h})
            pe.append(om.calcPotentialEnergy(state))
        gravity = (pe[0] - pe[1]) / (2 * h)  # dV/dq: what the muscles must hold
        names = forces.labels[1:]
        # where a moving point follows the coordinate OpenSim's formula skips its sliding:
        # -dL/dq there, OpenSim's central difference (FPL and APL about flexion)
        lengths = []
        for s in (1, -1):
            pose({**values, coordinate: values[coordinate] + s * h})
            lengths.append(np.array([ms.get(n).getLength(state) for n in names]))
        pose(values)
        arms = np.array([ms.get(n).computeMomentArm(state, cs.get(coordinate)) for n in names])
        moving = [i for i, n in enumerate(names) if _follows(osim, ms.get(n), coordinate)]
        assert len(moving) == (2 if coordinate == "flexion" else 0)
        arms[moving] = -(lengths[0] - lengths[1])[moving] / (2 * h)
        moment = forces.data[:, 1:] @ arms
        assert abs(gravity) > 1e-3
        np.testing.assert_allclose(moment, gravity, rtol=0, atol=1e-5)  # measured 1.8e-6 N m
