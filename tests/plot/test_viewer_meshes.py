"""Bone meshes named by an .osim file, drawn with their segments (issue 16).

No OpenSim geometry ships with the test files, so the meshes are written here: a
tetrahedron as VTK XML PolyData (``.vtp``, ascii and base64 binary, the format of
OpenSim's bones) and, with meshio, as STL. Truths: the vertices come back as written
(times ``scale_factors``), and at any pose each drawn vertex is the segment's rotation
times the local vertex plus its origin (carpus.kinematics).
"""

from __future__ import annotations

import base64
import shutil
import warnings

import numpy as np
import pytest

import carpus
from carpus.plot.viewer import _decimate, model_scene, read_bone_meshes, write_model_html

TET = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.03, 0.0], [0.0, 0.0, 0.01]])
FACES = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])


def write_vtp(path, points, faces, binary=False):
    conn = faces.ravel().astype(np.int32)
    offs = (3 * np.arange(1, len(faces) + 1)).astype(np.int32)
    pts = points.astype(np.float32).ravel()

    def arr(name, kind, data, n=None):
        comp = f' NumberOfComponents="{n}"' if n else ""
        if binary:
            raw = data.tobytes()
            text = base64.b64encode(np.uint32(len(raw)).tobytes() + raw).decode()
            return f'<DataArray type="{kind}" Name="{name}"{comp} format="binary">{text}</DataArray>'
        return f'<DataArray type="{kind}" Name="{name}"{comp} format="ascii">{" ".join(map(str, data))}</DataArray>'

    path.write_text(
        '<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">'
        f'<PolyData><Piece NumberOfPoints="{len(points)}" NumberOfPolys="{len(faces)}">'
        f'<Points>{arr("Points", "Float32", pts, 3)}</Points>'
        f'<Polys>{arr("connectivity", "Int32", conn)}{arr("offsets", "Int32", offs)}</Polys>'
        "</Piece></PolyData></VTKFile>\n")


@pytest.fixture
def arm26(opensim_dir, tmp_path):
    """arm26.osim in a temporary folder (never in the repository) with a Geometry/ folder."""
    shutil.copy(opensim_dir / "arm26.osim", tmp_path / "arm26.osim")
    (tmp_path / "Geometry").mkdir()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = carpus.load_model(str(tmp_path / "arm26.osim"))
    return tmp_path, model


@pytest.mark.parametrize("binary", [False, True])
def test_vtp_meshes_are_read_scaled_and_moved_with_their_segment(arm26, binary):
    folder, model = arm26
    write_vtp(folder / "Geometry" / "arm_r_humerus.vtp", TET, FACES, binary=binary)
    write_vtp(folder / "arm_r_ulna.vtp", TET * 2, FACES, binary=binary)  # beside the file
    found = read_bone_meshes(folder / "arm26.osim", model)
    by_name = {m.name: m for m in found.meshes}
    assert set(by_name) == {"arm_r_humerus.vtp", "arm_r_ulna.vtp"}
    hum = by_name["arm_r_humerus.vtp"]
    assert hum.kind == "bone" and model.segment_names[hum.segment] == "r_humerus"
    np.testing.assert_allclose(hum.vertices, TET, atol=1e-9)  # scale_factors 1 1 1 in arm26
    np.testing.assert_array_equal(np.sort(hum.triangles, axis=1), np.sort(FACES, axis=1))
    assert "arm_r_radius.vtp" in found.missing and len(found.missing) >= 20
    q = np.deg2rad([40.0, 90.0])
    scene = model_scene(model, q, meshes=found.meshes)
    kin = carpus.kinematics(model, q)
    ulna = next(w for w in scene.surfaces if w.name == "arm_r_ulna.vtp")
    s = ulna.segment
    np.testing.assert_allclose(ulna.vertices, (TET * 2) @ kin.rotation[s].T + kin.translation[s],
                               atol=1e-12)


def test_stl_with_meshio_and_a_mesh_too_large_is_reduced(arm26):
    meshio = pytest.importorskip("meshio")
    folder, model = arm26
    meshio.write_points_cells(str(folder / "Geometry" / "arm_r_humerus.stl"), TET,
                              [("triangle", FACES)])
    text = (folder / "arm26.osim").read_text().replace("arm_r_humerus.vtp", "arm_r_humerus.stl")
    (folder / "arm26.osim").write_text(text)
    found = read_bone_meshes(folder / "arm26.osim", model)
    (m,) = found.meshes
    np.testing.assert_allclose(m.vertices, TET, atol=1e-7)  # STL stores float32
    # vertex clustering: a 40x40 grid surface (3042 triangles) down to <= 500
    g = np.linspace(0.0, 0.04, 40)
    xx, yy = np.meshgrid(g, g)
    v = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    idx = np.arange(1600).reshape(40, 40)
    t = np.concatenate([np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel()]),
                        np.column_stack([idx[1:, 1:].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel()])])
    v2, t2 = _decimate(v, t, 500)
    assert 50 < len(t2) <= 500 and t2.max() < len(v2)
    assert np.all(v2.min(0) >= -1e-12) and np.all(v2.max(0) <= 0.04 + 1e-12)


def test_the_cli_draws_them_and_says_what_is_missing(arm26, capsys):
    from carpus.cli.main import main

    folder, _ = arm26
    write_vtp(folder / "Geometry" / "arm_r_humerus.vtp", TET, FACES)
    (folder / "Geometry" / "arm_r_ulna.vtp").write_text("<VTKFile type='UnstructuredGrid'/>")
    out = folder / "v.html"
    assert main(["view", str(folder / "arm26.osim"), "--steps", "3", "-o", str(out),
                 "--png", str(folder / "v.png")]) == 0
    err = capsys.readouterr().err
    note = [ln for ln in err.splitlines() if ln.startswith("carpus: note:")]
    assert len(note) == 1 and "1 of " in note[0] and "not found beside arm26.osim" in note[0]
    assert "1 skipped (arm_r_ulna.vtp: unreadable" in note[0]
    html = out.read_text()
    assert "bone arm_r_humerus.vtp" in html
    assert main(["view", str(folder / "arm26.osim"), "--steps", "3", "--no-meshes", "-o",
                 str(folder / "n.html")]) == 0
    assert "bone arm_r_humerus.vtp" not in (folder / "n.html").read_text()
    assert "carpus: note:" not in capsys.readouterr().err


def test_html_stays_small_with_meshes(arm26, tmp_path):
    folder, model = arm26
    write_vtp(folder / "Geometry" / "arm_r_humerus.vtp", TET, FACES)
    found = read_bone_meshes(folder / "arm26.osim", model)
    path = write_model_html(model, tmp_path / "m.html", steps=3, meshes=found.meshes)
    assert path.stat().st_size < 8_000_000
