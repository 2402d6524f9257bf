"""A 3-D view of a model: segments, joint axes, muscle paths, wrap surfaces, contact arcs.

:func:`model_scene` gathers, at one pose, everything there is to draw, in world
coordinates (m), from the model's own geometry functions: segment poses from
:func:`carpus.geometry.kinematics.kinematics`, each hinge's world axis from the chain
kernel that moves the segments, and each muscle's points, wraps and contact points
from its path set (via points and conditional points active at the pose; cylinder
contact from :meth:`carpus.geometry.paths.PointPathSet.wrap_state`; OpenSim wrap
contact from :class:`carpus.geometry.osim_wrap.OsimWrappedPathSet`, the same
computation as :func:`carpus.path_points`). :func:`model_figure` draws scenes with
plotly (an offline, self-contained HTML with :func:`write_model_html`);
:func:`model_png` draws the same view with matplotlib's 3-D axes (no browser).

Interaction (plotly frames, computed here once; the HTML holds them all):

* **one slider per coordinate** (the unlocked independent ones, or those asked for).
  With at most 3 slider coordinates and at most ``MAX_GRID_FRAMES`` poses, every
  combination of slider steps is precomputed (a grid of frames) and a few lines of
  JavaScript show the frame of the sliders' current steps, so the sliders combine.
  With more coordinates (e.g. the 10 of ``wrist.osim``), each slider moves its own
  coordinate from the base pose, the others at the base pose (frames one coordinate
  at a time; moving a second slider starts again from the base pose).
* **playback** of a motion (``motion=(t, q)``): a time slider and play/pause buttons,
  at most ``MAX_MOTION_FRAMES`` frames (evenly subsampled).
* **colour** of each muscle by its MTU length over ``l_opt cos(pennation) + l_ts``
  (1 at optimal fibre length and slack tendon; the length over the base-pose length
  where those are not known), its moment arm about one coordinate (mm), or its force
  (N) from a results table (interpolated at the motion's times, or its peak when
  there is no motion).

Departures: the contact arcs drawn on carpus cylinders are the exact helices of the
wrap (their angle from the wrap's arc length); on OpenSim wrap objects they are
drawn between the two contact points the wrap rules give, on the surface (shortest
helix on a cylinder, a great-circle arc of the normalised surface on spheres and
ellipsoids), not OpenSim's own display points; the lengths and moment arms are
unaffected. Infinite carpus cylinders are drawn over the stretch of their axis that
their muscles pass (a display choice). Bone meshes: :func:`read_bone_meshes` reads the
``Mesh`` geometry an OpenSim file attaches to its bodies (``.vtp`` read here; ``.stl``,
``.obj`` with meshio; found beside the file or in its ``Geometry/`` folder) as surfaces of kind
``bone``, which ``meshes=`` draws moved with their segments.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError

if TYPE_CHECKING:
    from matplotlib.figure import Figure as MplFigure

    from carpus.model import Model

__all__ = [
    "COLOR_BY",
    "MAX_GRID_FRAMES",
    "MAX_MOTION_FRAMES",
    "MuscleGeometry",
    "Scene",
    "WrapSurface",
    "BoneMeshes",
    "MAX_MESH_TRIANGLES",
    "read_bone_meshes",
    "model_figure",
    "model_png",
    "model_scene",
    "write_model_html",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

COLOR_BY = ("length", "moment-arm", "force", "none")
MAX_GRID_FRAMES = 150
MAX_MOTION_FRAMES = 200
_ROUND = 4  # decimals of a metre kept in the HTML (0.1 mm)
#: Triangles kept per bone mesh (vertex clustering beyond) [DEFAULT]: every slider frame
#: repeats the meshes of moving segments, so the page stays a few MB.
MAX_MESH_TRIANGLES = 1500


@dataclass(frozen=True, slots=True, kw_only=True)
class MuscleGeometry:
    """One muscle's drawn path at one pose (world frame, m).

    Attributes
    ----------
    name : muscle name.
    path : (n, 3) polyline: active points, contact points and the arcs between them.
    points : (k, 3) the active path points (origin, via points, insertion).
    conditional : (k,) bool, True for an active conditional point.
    arcs : per wrap in contact, (m, 3) points of the contact arc on the surface.
    """

    name: str
    path: FloatArray
    points: FloatArray
    conditional: NDArray[np.bool_]
    arcs: tuple[FloatArray, ...]


@dataclass(frozen=True, slots=True, kw_only=True)
class WrapSurface:
    """A wrap surface as a triangle mesh in its segment's frame.

    Attributes
    ----------
    name : wrap object (cylinder) name.   kind : ``cylinder``, ``sphere`` or ``ellipsoid``.
    segment : index of the segment carrying it.
    vertices : (n_v, 3) m, segment frame.   triangles : (n_t, 3) int vertex indices.
    """

    name: str
    kind: str
    segment: int
    vertices: FloatArray
    triangles: IntArray


@dataclass(frozen=True, slots=True, kw_only=True)
class Scene:
    """Everything drawn at one pose ``q`` (world frame, m).

    Attributes
    ----------
    q : (n_dof,) rad (m for sliders).
    rotation : (n_seg, 3, 3) segment-to-world; origin : (n_seg, 3) segment origins.
    hinge_point, hinge_axis : (n_hinge, 3) a world point on each hinge's axis and its
        unit direction (sliding hinges included).
    muscles : the point-path muscles (muscles with surrogate paths have no geometry).
    surfaces : wrap surfaces, each with ``vertices`` (n_v, 3) in world coordinates.
    length : (n_mus,) m; moment_arm : (n_mus, n_dof) m, every muscle.
    """

    q: FloatArray
    rotation: FloatArray
    origin: FloatArray
    hinge_point: FloatArray
    hinge_axis: FloatArray
    muscles: tuple[MuscleGeometry, ...]
    surfaces: tuple[WrapSurface, ...]
    length: FloatArray
    moment_arm: FloatArray


# --------------------------------------------------------------------------- geometry
def _unit(v: FloatArray) -> FloatArray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


def _perpendicular(a: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors completing ``a`` (unit) to a right-handed basis."""
    t = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = _unit(np.cross(a, t))
    return e1, np.cross(a, e1)


def _rotate(u: FloatArray, a: FloatArray, theta: float) -> FloatArray:
    """``u`` rotated by ``theta`` about the unit axis ``a`` (Rodrigues)."""
    c, s = math.cos(theta), math.sin(theta)
    return u * c + np.cross(a, u) * s + a * (a @ u) * (1 - c)


def _helix(p: FloatArray, q: FloatArray, centre: FloatArray, axis: FloatArray, radius: float,
           arc_length: float | None = None, n: int = 24) -> FloatArray:
    """Points (n, 3) of the helix from ``p`` to ``q`` on the cylinder (centre, axis, radius).

    With ``arc_length`` the turning angle is the one that length needs (the wrap may
    go the long way round); otherwise the shorter way.
    """
    a = _unit(np.asarray(axis, float))
    hp, hq = (p - centre) @ a, (q - centre) @ a
    up = _unit(p - centre - hp * a)
    uq = _unit(q - centre - hq * a)
    theta = math.atan2(float(np.cross(up, uq) @ a), float(up @ uq))
    if arc_length is not None and radius > 0:
        need = math.sqrt(max(arc_length ** 2 - (hq - hp) ** 2, 0.0)) / radius
        other = theta - math.copysign(2 * math.pi, theta) if theta != 0 else 2 * math.pi
        if abs(abs(other) - need) < abs(abs(theta) - need):
            theta = other
    t = np.linspace(0.0, 1.0, n)
    return np.array([centre + (hp + s * (hq - hp)) * a + radius * _rotate(up, a, s * theta)
                     for s in t])


def _surface_arc(p: FloatArray, q: FloatArray, dims: FloatArray, n: int = 24) -> FloatArray:
    """Arc (n, 3) from ``p`` to ``q`` on the ellipsoid of semi-axes ``dims`` (its frame):
    a great-circle arc of the unit sphere, mapped back by the semi-axes."""
    u, v = _unit(p / dims), _unit(q / dims)
    omega = math.acos(float(np.clip(u @ v, -1.0, 1.0)))
    t = np.linspace(0.0, 1.0, n)[:, None]
    if omega < 1e-9:
        w = u + t * (v - u)
    else:
        w = (np.sin((1 - t) * omega) * u + np.sin(t * omega) * v) / math.sin(omega)
    return (w / np.linalg.norm(w, axis=1, keepdims=True)) * dims


def _cylinder_mesh(point: FloatArray, axis: FloatArray, radius: float, lo: float, hi: float,
                   n: int = 24) -> tuple[FloatArray, IntArray]:
    a = _unit(np.asarray(axis, float))
    e1, e2 = _perpendicular(a)
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = radius * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    verts = np.concatenate([point + lo * a + ring, point + hi * a + ring])
    k = np.arange(n)
    k1 = (k + 1) % n
    tris = np.concatenate([np.stack([k, k1, k + n], 1), np.stack([k1, k1 + n, k + n], 1)])
    return verts, tris.astype(np.int64)


def _ellipsoid_mesh(dims: FloatArray, n_u: int = 12, n_v: int = 20) -> tuple[FloatArray, IntArray]:
    th = np.linspace(0, np.pi, n_u)
    ph = np.linspace(0, 2 * np.pi, n_v, endpoint=False)
    tt, pp = np.meshgrid(th, ph, indexing="ij")
    unit = np.stack([np.sin(tt) * np.cos(pp), np.sin(tt) * np.sin(pp), np.cos(tt)], -1)
    verts = (unit * dims).reshape(-1, 3)
    tris = []
    for i in range(n_u - 1):
        for j in range(n_v):
            a, b = i * n_v + j, i * n_v + (j + 1) % n_v
            c, d = a + n_v, b + n_v
            tris += [(a, b, c), (b, d, c)]
    return verts, np.array(tris, np.int64)


def _hinges(model: Model, q: FloatArray, kin: Any) -> tuple[FloatArray, FloatArray]:
    """World point and unit axis (n_hinge, 3) of every hinge at pose ``q`` (n_dof,)."""
    from carpus.geometry._kernels import chain_pose
    from carpus.geometry.kinematics import _hinge_amounts, expand_coordinates

    q_all, dq_all = expand_coordinates(model, q)
    amounts, grads = _hinge_amounts(model, q_all, dq_all)
    n_seg, n_dof, n_h = model.n_segments, model.n_dof, len(model.hinge_segment)
    amount = np.array([float(np.asarray(a)) for a in amounts], float).reshape(n_h)
    grad = np.array([np.asarray(g, float).reshape(n_dof) for g in grads]).reshape(n_h, n_dof)
    first = np.searchsorted(model.hinge_segment, np.arange(n_seg)).astype(np.int64)
    count = np.bincount(model.hinge_segment, minlength=n_seg).astype(np.int64)
    rot, trans = np.empty((n_seg, 3, 3)), np.empty((n_seg, 3))
    wj, vj = np.empty((n_seg, 3, n_dof)), np.empty((n_seg, 3, n_dof))
    hw, hc = np.empty((n_h, 3)), np.empty((n_h, 3))
    chain_pose(model.segment_parent, first, count, np.ascontiguousarray(model.hinge_axis),
               np.ascontiguousarray(model.hinge_point), np.ascontiguousarray(model.hinge_translation),
               amount, grad, np.ascontiguousarray(model.segment_rotation),
               np.ascontiguousarray(model.segment_offset), rot, trans, wj, vj, hw, hc)
    # a sliding hinge's point is unused by the kernel: draw it at the segment origin
    slide = np.asarray(model.hinge_translation, bool)
    hc[slide] = kin.translation[model.hinge_segment[slide]]
    return hc, hw


def _to_world(kin: Any, seg: int, local: FloatArray) -> FloatArray:
    return local @ kin.rotation[seg].T + kin.translation[seg]


def _point_set_muscles(model: Model, s: Any, q: FloatArray, kin: Any) -> list[MuscleGeometry]:
    from carpus.geometry.kinematics import expand_coordinates, point_positions

    q_all = expand_coordinates(model, q)[0]
    x = point_positions(kin, s.point_segment, s.point_local)
    active = s._active(q_all)
    ws = s.wrap_state(model, q)
    res = ws.result
    out = []
    for row in range(len(s.muscles)):
        path: list[FloatArray] = []
        pts, cond, arcs = [], [], []
        for i in range(int(s.n_points[row])):
            if active[row, i]:
                path.append(x[row, i])
                pts.append(x[row, i])
                cond.append(bool(s.condition_coordinate[row, i] >= 0))
            for k in np.flatnonzero((s.slot_row == row) & (s.slot_after == i)):
                if res.active[k]:
                    arc = _helix(res.tangent_in[k], res.tangent_out[k], ws.centre[k], ws.axis[k],
                                 float(ws.radius[k]), float(res.arc_length[k]))
                    path.extend(arc)
                    arcs.append(arc)
        out.append(MuscleGeometry(name=model.muscle_names[int(s.muscles[row])], path=np.array(path),
                                  points=np.array(pts).reshape(-1, 3), conditional=np.array(cond, bool),
                                  arcs=tuple(arcs)))
    return out


def _osim_set_muscles(model: Model, s: Any, q: FloatArray, kin: Any) -> list[MuscleGeometry]:
    from carpus.geometry._osim_wrap_kernels import CYLINDER
    from carpus.geometry.kinematics import expand_coordinates

    q_all = expand_coordinates(model, q)[0]
    out = []
    for row in range(len(s.muscles)):
        entries, _, total, ground = s._path(row, q_all, kin.rotation, kin.translation)
        total()
        path: list[FloatArray] = []
        pts, cond, arcs = [], [], []
        k = 0
        while k < len(entries):
            e = entries[k]
            at = np.array(ground(e), float)
            if e[0] == "p":
                path.append(at)
                pts.append(at)
                cond.append(bool(s.points[row][e[1]][2] >= 0))
                k += 1
                continue
            nxt = entries[k + 1] if k + 1 < len(entries) else None
            if nxt is not None and nxt[0] == "w" and nxt[1] == e[1]:
                o = int(s.wraps[row][e[1]][0])
                r, c = s._wrap_frame(o, kin.rotation, kin.translation)
                r, c = np.asarray(r, float), np.asarray(c, float)
                p1 = r.T @ (at - c)
                p2 = r.T @ (np.array(ground(nxt), float) - c)
                size = s.object_size[o]
                if s.object_kind[o] == CYLINDER:
                    local = _helix(p1, p2, np.zeros(3), np.array([0, 0, 1.0]), float(size[0]))
                else:
                    dims = size if s.object_kind[o] != CYLINDER and size[1] > 0 else np.full(3, size[0])
                    local = _surface_arc(p1, p2, np.asarray(dims, float))
                arc = local @ r.T + c
                path.extend(arc)
                arcs.append(arc)
                k += 2
            else:
                path.append(at)
                k += 1
        out.append(MuscleGeometry(name=model.muscle_names[int(s.muscles[row])], path=np.array(path),
                                  points=np.array(pts).reshape(-1, 3), conditional=np.array(cond, bool),
                                  arcs=tuple(arcs)))
    return out


def _surfaces(model: Model, q0: FloatArray) -> tuple[WrapSurface, ...]:
    """Wrap surfaces in their segment frames (carpus cylinders sized at pose ``q0``)."""
    from carpus.geometry._osim_wrap_kernels import CYLINDER, ELLIPSOID
    from carpus.geometry.kinematics import kinematics, point_positions
    from carpus.geometry.osim_wrap import OsimWrappedPathSet
    from carpus.geometry.paths import PointPathSet

    out: list[WrapSurface] = []
    kin = kinematics(model, q0)
    for s in model.paths:
        if isinstance(s, PointPathSet) and len(s.cylinder_radius):
            x = point_positions(kin, s.point_segment, s.point_local)
            for c in range(len(s.cylinder_radius)):
                seg, r = int(s.cylinder_segment[c]), float(s.cylinder_radius[c])
                a = _unit(np.asarray(s.cylinder_axis[c], float))
                p0 = np.asarray(s.cylinder_point[c], float)
                ts = []
                for k in np.flatnonzero(np.any(s.slot_cylinders == c, axis=1)):
                    row, after = int(s.slot_row[k]), int(s.slot_after[k])
                    for i in (after, min(after + 1, int(s.n_points[row]) - 1)):
                        local = kin.rotation[seg].T @ (x[row, i] - kin.translation[seg])
                        ts.append(float((local - p0) @ a))
                lo, hi = (min(ts), max(ts)) if ts else (0.0, 0.0)
                mid, half = 0.5 * (lo + hi), min(max(0.5 * (hi - lo) + 2 * r, 0.005), 0.06)
                v, t = _cylinder_mesh(p0, a, r, mid - half, mid + half)
                name = model.wrap_cylinder_names[int(s.cylinder_model_index[c])]
                out.append(WrapSurface(name=name, kind="cylinder", segment=seg, vertices=v,
                                       triangles=t))
        elif isinstance(s, OsimWrappedPathSet):
            names = _osim_object_names(model, s)
            for o in range(len(s.object_kind)):
                size = np.asarray(s.object_size[o], float)
                if s.object_kind[o] == CYLINDER:
                    v, t = _cylinder_mesh(np.zeros(3), np.array([0, 0, 1.0]), size[0],
                                          -size[1] / 2, size[1] / 2)
                    kind = "cylinder"
                elif s.object_kind[o] == ELLIPSOID:
                    v, t = _ellipsoid_mesh(size)
                    kind = "ellipsoid"
                else:
                    v, t = _ellipsoid_mesh(np.full(3, size[0]))
                    kind = "sphere"
                v = v @ np.asarray(s.object_rotation[o]).T + s.object_translation[o]
                out.append(WrapSurface(name=names[o], kind=kind, segment=int(s.object_segment[o]),
                                       vertices=v, triangles=t))
    return tuple(out)


@dataclass(frozen=True, slots=True, kw_only=True)
class BoneMeshes:
    """What :func:`read_bone_meshes` found.

    Attributes
    ----------
    meshes : surfaces of kind ``bone``, vertices (n_v, 3) m in their segment's frame.
    missing : mesh file names the model names but that were not found.
    skipped : one reason per mesh that was found but not used (unreadable, no
        triangles, attached to a frame that is not its body, a body carpus does not have).
    """

    meshes: tuple[WrapSurface, ...]
    missing: tuple[str, ...]
    skipped: tuple[str, ...]


def _triangles(cells: Any) -> IntArray:
    """Triangles (n, 3) of meshio cell blocks: triangles kept, quads and polygons fanned."""
    out = []
    for block in cells:
        data = np.asarray(block.data)
        if block.type in ("triangle", "quad", "polygon") or block.type.startswith("polygon"):
            if data.ndim != 2 or data.shape[1] < 3:
                continue
            for k in range(1, data.shape[1] - 1):
                out.append(data[:, [0, k, k + 1]])
    return np.concatenate(out).astype(np.int64) if out else np.zeros((0, 3), np.int64)


def _decimate(v: FloatArray, t: IntArray, limit: int) -> tuple[FloatArray, IntArray]:
    """Vertex clustering on a grid coarsened until at most ``limit`` triangles remain."""
    if len(t) <= limit:
        return v, t
    span = float(np.max(np.ptp(v, axis=0))) or 1.0
    cells = max(4, int(np.sqrt(limit)))
    while True:
        h = span / cells
        key = np.floor((v - v.min(axis=0)) / h).astype(np.int64)
        _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        inverse = inverse.reshape(-1)
        sums = np.zeros((len(first), 3))
        np.add.at(sums, inverse, v)
        counts = np.bincount(inverse, minlength=len(first))[:, None]
        tt = inverse[t]
        keep = (tt[:, 0] != tt[:, 1]) & (tt[:, 1] != tt[:, 2]) & (tt[:, 0] != tt[:, 2])
        tt = np.unique(np.sort(tt[keep], axis=1), axis=0)
        if len(tt) <= limit or cells <= 4:
            return sums / counts, tt
        cells = max(4, int(cells * 0.75))


_VTK_TYPES = {"Float32": "<f4", "Float64": "<f8", "Int8": "<i1", "UInt8": "<u1", "Int16": "<i2",
              "UInt16": "<u2", "Int32": "<i4", "UInt32": "<u4", "Int64": "<i8", "UInt64": "<u8"}


def _vtp_array(el: Any, header: str) -> NDArray[Any]:
    """One VTK XML ``DataArray``: ``ascii`` or ``binary`` (base64, uncompressed)."""
    import base64

    dtype = np.dtype(_VTK_TYPES[el.get("type", "Float32")])
    fmt = el.get("format", "ascii")
    text = (el.text or "").strip()
    if fmt == "ascii":
        return np.array(text.split(), dtype=np.float64).astype(dtype)
    if fmt == "binary":
        raw = base64.b64decode("".join(text.split()))
        skip = np.dtype(header).itemsize  # the byte count before the data
        return np.frombuffer(raw[skip:], dtype=dtype).copy()
    raise CarpusError(f"DataArray format {fmt!r} (only ascii and uncompressed binary are read)")


def _read_vtp(path: Path) -> tuple[FloatArray, IntArray]:
    """Points (n, 3) and triangles of a VTK XML PolyData file (OpenSim's ``.vtp`` bones).

    Polygons are fanned into triangles; compressed or appended data are refused (a
    CarpusError the caller reports)."""
    from lxml import etree

    root = etree.parse(str(path), etree.XMLParser(resolve_entities=False, no_network=True)).getroot()
    if root.get("type") != "PolyData" or root.get("compressor"):
        raise CarpusError(f"not an uncompressed VTK PolyData file (type={root.get('type')!r}, "
                          f"compressor={root.get('compressor')!r})")
    header = {"UInt64": "<u8"}.get(root.get("header_type", "UInt32"), "<u4")
    points, tris = [], []
    base = 0
    for piece in root.iter("Piece"):
        arr = piece.find("Points/DataArray")
        if arr is None:
            continue
        pts = _vtp_array(arr, header).astype(np.float64).reshape(-1, 3)
        polys = piece.find("Polys")
        if polys is not None:
            named = {d.get("Name"): d for d in polys.iter("DataArray")}
            conn = _vtp_array(named["connectivity"], header).astype(np.int64)
            offsets = _vtp_array(named["offsets"], header).astype(np.int64)
            start = 0
            for end in offsets:
                poly = conn[start:end]
                for k in range(1, len(poly) - 1):
                    tris.append((poly[0] + base, poly[k] + base, poly[k + 1] + base))
                start = end
        points.append(pts)
        base += len(pts)
    v = np.concatenate(points) if points else np.zeros((0, 3))
    t = np.array(tris, dtype=np.int64).reshape(-1, 3)
    return v, t


def read_bone_meshes(osim_path: str | Path, model: Model, *, folders: Sequence[str | Path] | None = None,
                     max_triangles: int = MAX_MESH_TRIANGLES) -> BoneMeshes:
    """The bone meshes an OpenSim file attaches to its bodies, in the segments' frames.

    Reads each ``Body``'s ``attached_geometry`` ``Mesh`` (``mesh_file``,
    ``scale_factors``; OpenSim 4 layout, ``socket_frame`` the body itself) and the mesh
    file: ``.vtp`` (VTK XML PolyData, ascii or uncompressed binary, read here: meshio
    has no PolyData reader) or, with meshio, ``.stl``, ``.obj``, ``.ply``, ..., looked up in
    ``folders`` (default: the file's folder and its ``Geometry/`` folder, as OpenSim's
    GUI does). Vertices are scaled by ``scale_factors`` (m, the body frame: carpus's
    segment frame of the same name); meshes larger than ``max_triangles`` are reduced
    by vertex clustering (a display choice).

    Parameters
    ----------
    osim_path : str or os.PathLike
        The ``.osim`` file ``model`` was read from.
    model : Model
    folders : sequence of paths, optional
    max_triangles : int

    Returns
    -------
    BoneMeshes
        Files other than ``.vtp`` count as missing when meshio is not installed.

    Raises
    ------
    FileFormatError
        When ``osim_path`` is not readable XML.
    """
    from lxml import etree

    from carpus.errors import FileFormatError

    path = Path(osim_path)
    try:
        root = etree.parse(str(path), etree.XMLParser(resolve_entities=False, no_network=True)).getroot()
    except (OSError, etree.XMLSyntaxError) as exc:
        raise FileFormatError(f"{path}: cannot read its geometry: {exc}") from None
    search = [Path(f) for f in folders] if folders is not None else [path.parent, path.parent / "Geometry"]
    try:
        import meshio
    except ImportError:
        meshio = None
    meshes: list[WrapSurface] = []
    missing: list[str] = []
    skipped: list[str] = []
    for body in root.iter("Body"):
        name = body.get("name", "")
        for mesh in body.iter("Mesh"):
            file_el = mesh.find("mesh_file")
            if file_el is None or not (file_el.text or "").strip():
                continue
            fname = file_el.text.strip()
            frame = (mesh.findtext("socket_frame") or "..").strip()
            found = next((d / fname for d in search if (d / fname).is_file()), None)
            if found is None or (meshio is None and found.suffix.lower() != ".vtp"):
                missing.append(fname)
                continue
            if frame not in ("..", name, f"../{name}"):
                skipped.append(f"{fname}: attached to frame {frame!r}, not its body {name!r}")
                continue
            if name not in model.segment_index:
                skipped.append(f"{fname}: body {name!r} is not a segment of {model.name!r}")
                continue
            try:
                if found.suffix.lower() == ".vtp":  # VTK XML PolyData: read here (meshio has no reader)
                    v, t = _read_vtp(found)
                else:
                    import warnings

                    # meshio's STL format sniffing overflows a numpy integer on text files
                    with warnings.catch_warnings(), np.errstate(all="ignore"):
                        warnings.simplefilter("ignore", RuntimeWarning)
                        m = meshio.read(str(found))
                    v, t = np.asarray(m.points, dtype=np.float64)[:, :3], _triangles(m.cells)
            except Exception as exc:  # noqa: BLE001 - any reader failure is reported, not fatal
                skipped.append(f"{fname}: unreadable ({type(exc).__name__}: {exc})")
                continue
            if not len(t) or not np.all(np.isfinite(v)):
                skipped.append(f"{fname}: no triangles or non-finite points")
                continue
            scale = np.array([float(x) for x in (mesh.findtext("scale_factors") or "1 1 1").split()][:3])
            v, t = _decimate(v * scale, t, int(max_triangles))
            meshes.append(WrapSurface(name=fname, kind="bone", segment=model.segment(name), vertices=v,
                                      triangles=t))
    return BoneMeshes(meshes=tuple(meshes), missing=tuple(missing), skipped=tuple(skipped))


def _osim_object_names(model: Model, s: Any) -> list[str]:
    """Names of an OpenSim path set's wrap objects (the set keeps only indices)."""
    return [f"wrap {o} ({model.segment_names[int(seg)]})" for o, seg in enumerate(s.object_segment)]


def model_scene(model: Model, q: Any = None, *, surfaces: tuple[WrapSurface, ...] | None = None,
                meshes: Sequence[WrapSurface] = ()) -> Scene:
    """Everything to draw at pose ``q`` (n_dof,) rad (default: the model's default pose).

    ``surfaces`` (from an earlier scene) are reused instead of being sized again, so a
    sequence of scenes draws the same meshes moved with their segments. ``meshes``
    (segment frames, e.g. :func:`read_bone_meshes`) are added to freshly sized surfaces.
    """
    from carpus.geometry.kinematics import kinematics
    from carpus.geometry.osim_wrap import OsimWrappedPathSet
    from carpus.geometry.paths import PointPathSet, length, moment_arms

    q = model.check_q(model.coordinate_default if q is None else np.asarray(q, float))
    if q.ndim != 1:
        raise CarpusError(f"model_scene: q must be one pose of shape ({model.n_dof},); got {q.shape}")
    kin = kinematics(model, q)
    hp, ha = _hinges(model, q, kin)
    muscles: list[MuscleGeometry] = []
    for s in model.paths:
        if isinstance(s, PointPathSet):
            muscles += _point_set_muscles(model, s, q, kin)
        elif isinstance(s, OsimWrappedPathSet):
            muscles += _osim_set_muscles(model, s, q, kin)
    if surfaces is None:
        surfaces = _surfaces(model, q) + tuple(meshes)
    world = tuple(WrapSurface(name=w.name, kind=w.kind, segment=w.segment,
                              vertices=_to_world(kin, w.segment, w.vertices), triangles=w.triangles)
                  for w in surfaces)
    return Scene(q=q, rotation=kin.rotation, origin=kin.translation, hinge_point=hp, hinge_axis=ha,
                 muscles=tuple(muscles), surfaces=world, length=length(model, q),
                 moment_arm=moment_arms(model, q))


# --------------------------------------------------------------------------- colouring
def _normalised_length(model: Model, length: FloatArray, base: FloatArray) -> FloatArray:
    ref = model.optimal_fiber_length * np.cos(model.pennation_angle) + model.tendon_slack_length
    ok = np.isfinite(ref) & (ref > 0)
    return np.where(ok, length / np.where(ok, ref, 1.0), length / base)


@dataclass(frozen=True, slots=True, kw_only=True)
class _Colouring:
    label: str
    lo: float
    hi: float
    scale: str


def _colour_values(model: Model, scenes: Sequence[Scene], color_by: str, coordinate: int,
                   force: FloatArray | None) -> tuple[FloatArray, _Colouring | None]:
    """(n_scene, n_mus) colour values and their scale."""
    n = len(scenes)
    if color_by == "none":
        return np.zeros((n, model.n_muscles)), None
    if color_by == "force":
        if force is None:
            raise CarpusError("color_by='force' needs forces (results=...)")
        v = np.broadcast_to(force, (n, model.n_muscles))
        hi = float(np.max(v[np.isfinite(v)])) if np.isfinite(v).any() else 1.0
        return v, _Colouring(label="force (N)", lo=0.0, hi=max(hi, 1e-9), scale="Reds")
    if color_by == "length":
        base = scenes[0].length
        v = np.array([_normalised_length(model, s.length, base) for s in scenes])
        fin = v[np.isfinite(v)]
        lo = min(float(fin.min()), 0.9) if fin.size else 0.9
        hi = max(float(fin.max()), 1.1) if fin.size else 1.1
        return v, _Colouring(label="MTU length / (l_opt cos α + l_ts)", lo=lo, hi=hi,
                             scale="Viridis")
    v = np.array([s.moment_arm[:, coordinate] for s in scenes]) * 1e3
    m = float(np.max(np.abs(v[np.isfinite(v)]))) if np.isfinite(v).any() else 1.0
    name = model.coordinate_names[coordinate]
    unit = "mm" if model.coordinate_rotational[coordinate] else "mm/m x 1e3"
    return v, _Colouring(label=f"moment arm, {name} ({unit})", lo=-max(m, 1e-6), hi=max(m, 1e-6),
                         scale="RdBu")


# --------------------------------------------------------------------------- plotly
def _r(a: Any) -> Any:
    return np.round(np.asarray(a, float), _ROUND)


def _lines(segments: list[tuple[FloatArray, FloatArray]]) -> tuple[list, list, list]:
    """x, y, z lists of disjoint segments separated by None."""
    xs: list = []
    ys: list = []
    zs: list = []
    for a, b in segments:
        xs += [float(a[0]), float(b[0]), None]
        ys += [float(a[1]), float(b[1]), None]
        zs += [float(a[2]), float(b[2]), None]
    return xs, ys, zs


def _focus(scene: Scene) -> FloatArray:
    """Points (n, 3) the view frames: the muscle paths, and the segment origins near them
    (a far ground origin would shrink the wrist to a dot); all origins without paths."""
    paths = [m.path for m in scene.muscles if len(m.path)]
    if not paths:
        return np.asarray(scene.origin)
    p = np.concatenate(paths)
    lo, hi = p.min(axis=0), p.max(axis=0)
    margin = 0.25 * float(np.max(hi - lo))
    near = np.all((scene.origin >= lo - margin) & (scene.origin <= hi + margin), axis=1)
    return np.concatenate([p, scene.origin[near]])


def _size(scene: Scene) -> float:
    allp = _focus(scene)
    span = float(np.max(np.ptp(allp, axis=0))) if len(allp) > 1 else 0.0
    return span if span > 1e-6 else 0.1


def _hex(colour: _Colouring | None, v: float) -> str:
    """The colour of value ``v`` on the scale (a plotly scale name, via matplotlib)."""
    import matplotlib as mpl

    if colour is None or not math.isfinite(v):
        return "#9467bd"
    cmap = mpl.colormaps[_MPL_SCALE[colour.scale]]
    x = (v - colour.lo) / (colour.hi - colour.lo) if colour.hi > colour.lo else 0.5
    return mpl.colors.to_hex(cmap(min(max(x, 0.0), 1.0)))


_MPL_SCALE = {"Viridis": "viridis", "RdBu": "RdBu", "Reds": "Reds"}


def _scene_traces(model: Model, scene: Scene, values: FloatArray, colour: _Colouring | None,
                  scale: float) -> list[dict[str, Any]]:
    """Plotly traces (plain dicts) of one scene, always in the same order (frames rely on it)."""
    traces: list[dict[str, Any]] = []
    parent = model.segment_parent
    bones = [(scene.origin[p], scene.origin[s]) for s, p in enumerate(parent) if p >= 0]
    x, y, z = _lines(bones)
    traces.append({"type": "scatter3d", "x": x, "y": y, "z": z, "mode": "lines", "name": "segments",
                       "line": {"color": "#888888", "width": 5}, "hoverinfo": "skip"})
    ax_len = 0.12 * scale
    for k, col in enumerate(("#d62728", "#2ca02c", "#1f77b4")):
        segs = [(scene.origin[s], scene.origin[s] + ax_len * scene.rotation[s][:, k])
                for s in range(model.n_segments)]
        x, y, z = _lines(segs)
        traces.append({"type": "scatter3d", "x": x, "y": y, "z": z, "mode": "lines",
                           "name": "segment frames (x red, y green, z blue)",
                           "legendgroup": "frames", "showlegend": k == 0,
                           "line": {"color": col, "width": 3}, "hoverinfo": "skip"})
    hinge_names = [model.all_coordinate_names[c] if c >= 0 else "fixed"
                   for c in model.hinge_coordinate]
    jl = 0.35 * scale
    segs = [(p - jl * a, p + jl * a) for p, a in zip(scene.hinge_point, scene.hinge_axis, strict=True)]
    x, y, z = _lines(segs)
    text = [t for n in hinge_names for t in (n, n, None)]
    traces.append({"type": "scatter3d", "x": x, "y": y, "z": z, "mode": "lines", "name": "joint axes",
                       "text": text, "hoverinfo": "text",
                       "line": {"color": "black", "width": 4, "dash": "dash"}})
    for mg in scene.muscles:
        v = float(values[model.muscle_index[mg.name]])
        label = "" if colour is None else f"<br>{colour.label}: {v:.4g}"
        p = _r(mg.path).reshape(-1, 3)
        traces.append({"type": "scatter3d", "x": p[:, 0].tolist(), "y": p[:, 1].tolist(),
                           "z": p[:, 2].tolist(), "mode": "lines", "name": mg.name,
                           "line": {"color": _hex(colour, v), "width": 6}, "legendgroup": "muscles",
                           "hovertemplate": f"{mg.name}{label}<extra></extra>"})
    empty = np.zeros((0, 3))
    via = np.concatenate([m.points[~m.conditional] for m in scene.muscles]) if scene.muscles else empty
    cond = np.concatenate([m.points[m.conditional] for m in scene.muscles]) if scene.muscles else empty
    for pts, name, col in ((via, "path points", "#333333"),
                           (cond, "conditional points (active)", "#ff7f0e")):
        p = _r(pts).reshape(-1, 3)
        traces.append({"type": "scatter3d", "x": p[:, 0].tolist(), "y": p[:, 1].tolist(),
                           "z": p[:, 2].tolist(), "mode": "markers", "name": name,
                           "marker": {"size": 3, "color": col}, "hoverinfo": "skip"})
    ax_: list = []
    ay_: list = []
    az_: list = []
    for m in scene.muscles:
        for a in m.arcs:
            ar = _r(a)
            ax_ += ar[:, 0].tolist() + [None]
            ay_ += ar[:, 1].tolist() + [None]
            az_ += ar[:, 2].tolist() + [None]
    traces.append({"type": "scatter3d", "x": ax_, "y": ay_, "z": az_, "mode": "lines", "name": "contact arcs",
                       "line": {"color": "#17becf", "width": 10}, "hoverinfo": "skip"})
    for w in scene.surfaces:
        v = _r(w.vertices)
        traces.append({"type": "mesh3d", "x": v[:, 0].tolist(), "y": v[:, 1].tolist(),
                           "z": v[:, 2].tolist(), "i": w.triangles[:, 0].tolist(),
                           "j": w.triangles[:, 1].tolist(), "k": w.triangles[:, 2].tolist(),
                           "name": f"{w.kind} {w.name}",
                           "color": _SURFACE_COLOUR.get(w.kind, "#8c564b"),
                           "opacity": 0.45 if w.kind == "bone" else 0.25, "hoverinfo": "name",
                           "showlegend": False, "flatshading": True})
    return traces


_SURFACE_COLOUR = {"cylinder": "#bcbd22", "bone": "#c8bfa8"}


def _colourbar(colour: _Colouring) -> dict[str, Any]:
    """An invisible trace that only shows the muscles' colour scale."""
    return {"type": "scatter3d", "x": [None], "y": [None], "z": [None], "mode": "markers", "showlegend": False,
                "hoverinfo": "skip", "name": "colour scale",
                "marker": {"size": 0.1, "color": [colour.lo], "colorscale": colour.scale, "cmin": colour.lo,
                            "cmax": colour.hi, "showscale": True,
                            "colorbar": {"title": {"text": colour.label, "side": "right"}, "len": 0.6, "x": 1.0}}}


def _frame_data(trace: dict[str, Any]) -> dict[str, Any]:
    """What changes between frames: coordinates, muscle colours and hover text."""
    out = {k: trace[k] for k in ("type", "x", "y", "z", "hovertemplate") if k in trace}
    if trace["type"] == "scatter3d" and trace.get("legendgroup") == "muscles":
        out["line"] = {"color": trace["line"]["color"]}
    return out


def _r_list(xs: list) -> list:
    return [None if v is None else round(v, _ROUND) for v in xs]


def _moving_segments(model: Model) -> NDArray[np.bool_]:
    has = np.bincount(model.hinge_segment, minlength=model.n_segments) > 0
    moving = np.zeros(model.n_segments, bool)
    for s, p in enumerate(model.segment_parent):
        moving[s] = has[s] or (p >= 0 and moving[p])
    return moving


def _slider_coordinates(model: Model, coordinates: Sequence[str] | None) -> list[int]:
    if coordinates is None:
        return [j for j in range(model.n_dof) if not model.coordinate_locked[j]]
    return [model.coordinate(c) for c in coordinates]


def _steps(model: Model, j: int, n: int) -> FloatArray:
    lo, hi = (float(v) for v in model.coordinate_range[j])
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        raise CarpusError(f"coordinate {model.coordinate_names[j]!r}: range {lo}..{hi} cannot "
                          "be sampled for a slider")
    return np.linspace(lo, hi, n)


def _fmt(model: Model, j: int, value: float) -> str:
    return f"{float(model.to_display(np.array([value if k == j else 0.0 for k in range(model.n_dof)]))[j]):.0f}"


_PAGE_JS = """
(function () {
  var gd = document.getElementById('{plot_id}');
  var state = STATE;  // slider steps of a combined grid; null otherwise
  function show(name) {
    return Plotly.animate(gd, [name], {mode: 'immediate', frame: {duration: 0, redraw: true},
                                       transition: {duration: 0}});
  }
  if (state !== null) {
    gd.on('plotly_sliderchange', function (e) {
      var v = String(e.step.value).split(':');
      if (v.length !== 2 || v[0] === 't' || v[0] === 's') { return; }
      state[parseInt(v[0], 10)] = parseInt(v[1], 10);
      show('g' + state.join('_'));
    });
  }
  // model.html#frame=NAME opens at that frame, its sliders moved there
  var m = /frame=([A-Za-z0-9_]+)/.exec(window.location.hash);
  if (m) {
    var name = m[1], upd = {};
    (gd.layout.sliders || []).forEach(function (sl, k) {
      sl.steps.forEach(function (st, i) {
        if (st.args && st.args[0] && st.args[0][0] === name) { upd['sliders[' + k + '].active'] = i; }
      });
    });
    if (state !== null && name.charAt(0) === 'g') {
      name.slice(1).split('_').forEach(function (v, k) {
        state[k] = parseInt(v, 10);
        upd['sliders[' + k + '].active'] = state[k];
      });
    }
    Plotly.relayout(gd, upd).then(function () { return show(name); });
  }
})();
"""


@dataclass(frozen=True, slots=True, kw_only=True)
class _Built:
    figure: Any
    post_script: str | None


def _build(model: Model, q: Any, *, color_by: str, coordinate: str | None,
           coordinates: Sequence[str] | None, steps: int | None,
           motion: tuple[Any, Any] | None, force: tuple[Any, Any] | None,
           title: str | None, sliders: bool, meshes: Sequence[WrapSurface] = ()) -> _Built:
    import itertools

    import plotly.graph_objects as go

    if color_by not in COLOR_BY:
        raise CarpusError(f"color_by {color_by!r}: choose one of {', '.join(COLOR_BY)}")
    base = model.check_q(model.coordinate_default if q is None else np.asarray(q, float))
    if base.shape != (model.n_dof,):
        raise CarpusError(f"q must be one pose of shape ({model.n_dof},); got {base.shape}")
    cj = model.coordinate(coordinate) if coordinate is not None else 0
    first = model_scene(model, base, meshes=meshes)
    surfaces = tuple(WrapSurface(name=w.name, kind=w.kind, segment=w.segment,
                                 vertices=_from_world(first, w), triangles=w.triangles)
                     for w in first.surfaces)
    # poses of the frames ----------------------------------------------------------
    frame_poses: list[FloatArray] = []
    frame_names: list[str] = []
    slider_specs: list[dict[str, Any]] = []
    post = None
    mt = mq = None
    if motion is not None:
        mt, mq = np.asarray(motion[0], float), model.check_q(np.asarray(motion[1], float))
        if mt.ndim != 1 or mq.shape != (len(mt), model.n_dof) or len(mt) < 1:
            raise CarpusError(f"motion: expected t (n,) and q (n, {model.n_dof}); got "
                              f"{mt.shape} and {mq.shape}")
        pick = np.unique(np.linspace(0, len(mt) - 1, min(len(mt), MAX_MOTION_FRAMES)).round().astype(int))
        mt, mq = mt[pick], mq[pick]
        for k in range(len(mt)):
            frame_poses.append(mq[k])
            frame_names.append(f"t{k}")
        slider_specs.append({"kind": "time", "coordinate": -1, "labels": [f"{v:.3g}" for v in mt],
                                 "names": list(frame_names), "active": 0, "prefix": "t (s) = "})
        base = mq[0]
        first = model_scene(model, base, surfaces=surfaces)
    elif sliders:
        js = _slider_coordinates(model, coordinates)
        if js:
            grid = len(js) <= 3
            n = steps
            if n is None:
                n = max(3, int(MAX_GRID_FRAMES ** (1 / len(js)))) if grid else 13
                n = min(n, 29) if grid else n
            if grid and n ** len(js) > MAX_GRID_FRAMES:
                grid = False
            values = {j: _steps(model, j, n) for j in js}
            start = {j: int(np.argmin(np.abs(values[j] - base[j]))) for j in js}
            for j in js:  # the base pose is one of the steps (the nearest step moves there)
                values[j][start[j]] = base[j]
            if grid:
                for idx in itertools.product(*(range(n) for _ in js)):
                    qq = base.copy()
                    for j, i in zip(js, idx, strict=True):
                        qq[j] = values[j][i]
                    frame_poses.append(qq)
                    frame_names.append("g" + "_".join(map(str, idx)))
                state = [start[j] for j in js]
                post = "[" + ",".join(map(str, state)) + "]"
                base = base.copy()
                for j in js:
                    base[j] = values[j][start[j]]
                first = model_scene(model, base, surfaces=surfaces)
            for s_i, j in enumerate(js):
                names = []
                for i in range(n):
                    if not grid:
                        qq = base.copy()
                        qq[j] = values[j][i]
                        frame_poses.append(qq)
                        frame_names.append(f"c{j}_{i}")
                    names.append(f"c{j}_{i}")
                unit = model.display_unit(j)
                slider_specs.append({"kind": "grid" if grid else "single", "coordinate": j, "index": s_i,
                                         "labels": [_fmt(model, j, v) for v in values[j]],
                                         "names": names, "active": start[j],
                                         "prefix": f"{model.coordinate_names[j]} ({unit}) = "})
    # colours ----------------------------------------------------------------------
    scenes = [model_scene(model, p, surfaces=surfaces) for p in frame_poses]
    force_now: FloatArray | None = None
    force_title = ""
    if force is not None:
        ft, fv = np.asarray(force[0], float), np.asarray(force[1], float)
        if fv.shape != (len(ft), model.n_muscles):
            raise CarpusError(f"force: expected (n_t, {model.n_muscles}) values; got {fv.shape}")
        if mt is not None:
            force_now = np.stack([np.interp(mt, ft, fv[:, i]) for i in range(model.n_muscles)], 1)
            force_title = "force at the motion's times"
        else:
            a = np.abs(fv)
            ok = np.isfinite(a)
            force_now = np.where(ok.any(axis=0), np.where(ok, a, 0.0).max(axis=0), np.nan)[None, :]
            force_title = "peak force over the run"
        if color_by == "length":
            color_by = "force"
    all_scenes = [first] + scenes
    fall = None
    if force_now is not None:
        fall = force_now if force_now.shape[0] == 1 else np.concatenate([force_now[:1], force_now])
    values, colour = _colour_values(model, all_scenes, color_by, cj, fall)
    scale = _size(first)
    traces = _scene_traces(model, first, values[0], colour, scale)
    lo, hi = _bounds(all_scenes, scale)
    moving = _moving_segments(model)
    n_fixed = len(traces) - len(first.surfaces)
    dynamic = list(range(n_fixed)) + [n_fixed + k for k, w in enumerate(first.surfaces)
                                      if moving[w.segment]]
    if colour is not None:
        traces.append(_colourbar(colour))
    frames = []
    for k, (name, sc) in enumerate(zip(frame_names, scenes, strict=True)):
        tr = _scene_traces(model, sc, values[k + 1], colour, scale)
        frames.append({"name": name, "data": [_frame_data(tr[i]) for i in dynamic], "traces": dynamic})
    # sliders and buttons ------------------------------------------------------------
    layout_sliders = []
    for k, spec in enumerate(slider_specs):
        steps_ = []
        for i, (lab, nm) in enumerate(zip(spec["labels"], spec["names"], strict=True)):
            if spec["kind"] == "grid":
                steps_.append({"method": "skip", "label": lab, "value": f"{spec['index']}:{i}", "args": [None]})
            else:
                steps_.append({"method": "animate", "label": lab,
                                   "value": ("t:" if spec["kind"] == "time" else "s:") + str(i),
                                   "args": [[nm], {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                                                    "transition": {"duration": 0}}]})
        layout_sliders.append({"active": spec["active"], "steps": steps_, "x": 0.05, "len": 0.9,
                                   "y": -0.02 - 0.1 * k, "yanchor": "top",
                                   "currentvalue": {"prefix": spec["prefix"]},
                                   "pad": {"t": 30, "b": 0}})
    updatemenus = []
    if motion is not None:
        updatemenus.append({"type": "buttons", "showactive": False, "x": 0.0, "y": 1.05, "xanchor": "left",
                                "buttons": [{"label": "play", "method": "animate",
                                              "args": [None, {"frame": {"duration": 50, "redraw": True},
                                                               "fromcurrent": True, "transition": {"duration": 0}}]},
                                         {"label": "pause", "method": "animate",
                                              "args": [[None], {"mode": "immediate", "frame": {"duration": 0, "redraw": False},
                                                                 "transition": {"duration": 0}}]}]})
    heading = title if title is not None else f"{model.name}"
    if force_title:
        heading += f" (colour: {force_title})"
    layout = {
        "title": {"text": heading, "x": 0.02},
        "scene": {
            "aspectmode": "manual",
            "aspectratio": {a: float(v) for a, v in zip(
                "xyz", (hi - lo) / max(float(np.max(hi - lo)), 1e-9), strict=True)},
            "xaxis": {"title": {"text": "x (m)"}, "range": [float(lo[0]), float(hi[0])], "autorange": False},
            "yaxis": {"title": {"text": "y (m)"}, "range": [float(lo[1]), float(hi[1])], "autorange": False},
            "zaxis": {"title": {"text": "z (m)"}, "range": [float(lo[2]), float(hi[2])], "autorange": False},
            "camera": {"up": {"x": 0, "y": 1, "z": 0}, "eye": {"x": 0.95, "y": 0.5, "z": 1.25}}},
        "sliders": layout_sliders, "updatemenus": updatemenus,
        "margin": {"l": 0, "r": 0, "t": 40, "b": 20 + 90 * len(layout_sliders)},
        "height": 700 + 90 * len(layout_sliders),
        "legend": {"itemsizing": "constant", "x": 0.0, "y": 0.95, "xanchor": "left", "yanchor": "top",
                    "bgcolor": "rgba(255,255,255,0.6)"},
        "paper_bgcolor": "white",
    }
    # plain dicts, not validated trace by trace (the frames would take seconds)
    fig = go.Figure({"data": traces, "layout": layout, "frames": frames}, _validate=False)
    return _Built(figure=fig, post_script=_PAGE_JS.replace("STATE", post or "null"))


def _bounds(scenes: Sequence[Scene], scale: float) -> tuple[FloatArray, FloatArray]:
    """Axis ranges (3,) that hold every frame (fixed, so the view does not jump)."""
    pts = [_focus(s) for s in scenes] + [w.vertices for s in scenes for w in s.surfaces]
    if not any(s.muscles for s in scenes):  # segments only: their frames and joint axes
        pts += [s.origin + 0.12 * scale * s.rotation[..., k] for s in scenes for k in range(3)]
        pts += [s.hinge_point + sign * 0.35 * scale * s.hinge_axis for s in scenes
                for sign in (-1.0, 1.0)]
    allp = np.concatenate(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]  # a point that could not be computed
    if not len(allp):
        allp = np.zeros((1, 3))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = max(float(np.max(hi - lo)), 1e-3)
    mid = 0.5 * (lo + hi)
    lo, hi = np.minimum(lo, mid - 0.05 * span), np.maximum(hi, mid + 0.05 * span)
    pad = 0.05 * span
    return np.round(lo - pad, 4), np.round(hi + pad, 4)


def _from_world(scene: Scene, w: WrapSurface) -> FloatArray:
    r, t = scene.rotation[w.segment], scene.origin[w.segment]
    return (w.vertices - t) @ r


def model_figure(model: Model, q: Any = None, *, color_by: str = "length",
                 coordinate: str | None = None, coordinates: Sequence[str] | None = None,
                 steps: int | None = None, motion: tuple[Any, Any] | None = None,
                 force: tuple[Any, Any] | None = None, title: str | None = None,
                 sliders: bool = True, meshes: Sequence[WrapSurface] = ()) -> Any:
    """An interactive plotly figure of ``model``.

    Parameters
    ----------
    model : Model
    q : (n_dof,) rad, base pose (default: the model's default pose).
    color_by : ``length`` (MTU length over l_opt cos α + l_ts), ``moment-arm`` (about
        ``coordinate``, mm), ``force`` (needs ``force``) or ``none``. Given ``force``,
        ``length`` turns into ``force``.
    coordinate : coordinate of the moment-arm colours (default: the first).
    coordinates : coordinates with a slider (default: every unlocked one).
    steps : slider steps per coordinate (default: as many as the grid budget allows,
        13 per coordinate beyond 3 coordinates).
    motion : (t (n,) s, q (n, n_dof) rad): playback frames instead of sliders.
    force : (t (n_t,) s, f (n_t, n_mus) N) muscle forces, e.g. a static-optimisation
        or simulation output; interpolated at the motion's times, else their peak.
    title : figure title (default: the model's name).
    sliders : False for a single static view.
    meshes : bone meshes in their segments' frames (:func:`read_bone_meshes`).

    Returns
    -------
    plotly.graph_objects.Figure
    """
    return _build(model, q, color_by=color_by, coordinate=coordinate, coordinates=coordinates,
                  steps=steps, motion=motion, force=force, title=title, sliders=sliders,
                  meshes=meshes).figure


def write_model_html(model: Model, path: str | Path, q: Any = None, **kwargs: Any) -> Path:
    """Write :func:`model_figure` (same keywords) as one self-contained, offline HTML file.

    The plotly JavaScript is embedded (``include_plotlyjs=True``), so the page needs no
    network. A short script (``post_script``) shows, with combined sliders, the frame of
    the sliders' current steps, and opens ``model.html#frame=NAME`` at frame NAME (its
    sliders moved there; names ``g<i>_<j>...`` on a grid, ``c<coordinate>_<step>``
    one coordinate at a time, ``t<k>`` in playback). Written atomically.
    """
    from carpus.io import atomic_write_text

    built = _build(model, q, color_by=kwargs.pop("color_by", "length"),
                   coordinate=kwargs.pop("coordinate", None),
                   coordinates=kwargs.pop("coordinates", None), steps=kwargs.pop("steps", None),
                   motion=kwargs.pop("motion", None), force=kwargs.pop("force", None),
                   title=kwargs.pop("title", None), sliders=kwargs.pop("sliders", True),
                   meshes=kwargs.pop("meshes", ()))
    if kwargs:
        raise CarpusError(f"write_model_html: unknown options {', '.join(sorted(kwargs))}")
    html = built.figure.to_html(include_plotlyjs=True, full_html=True, auto_play=False,
                                post_script=built.post_script, div_id="carpus-model",
                                config={"displaylogo": False, "responsive": True})
    return atomic_write_text(path, html)


# --------------------------------------------------------------------------- matplotlib
def model_png(model: Model, path: str | Path | None = None, q: Any = None, *,
              color_by: str = "length", coordinate: str | None = None,
              force: Mapping[str, float] | FloatArray | None = None, title: str | None = None,
              elev: float = 20.0, azim: float = 45.0, meshes: Sequence[WrapSurface] = ()) -> MplFigure:
    """The same view with matplotlib's 3-D axes; saved to ``path`` (PNG) when given.

    ``meshes``: bone meshes in their segments' frames (:func:`read_bone_meshes`).

    ``force`` is (n_mus,) N (or a mapping muscle -> N) for ``color_by="force"``.
    Returns the figure (closed after saving when ``path`` is given).
    """
    import matplotlib as mpl
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if color_by not in COLOR_BY:
        raise CarpusError(f"color_by {color_by!r}: choose one of {', '.join(COLOR_BY)}")
    scene = model_scene(model, q, meshes=meshes)
    f = None
    if force is not None:
        if isinstance(force, Mapping):
            f = np.array([float(force.get(n, np.nan)) for n in model.muscle_names])
        else:
            f = np.asarray(force, float).reshape(model.n_muscles)
        if color_by == "length":
            color_by = "force"
    cj = model.coordinate(coordinate) if coordinate is not None else 0
    values, colour = _colour_values(model, [scene], color_by, cj, None if f is None else f[None])
    fig = plt.figure(figsize=(8, 7), constrained_layout=True)
    ax = fig.add_subplot(projection="3d")
    scale = _size(scene)

    def up(p: FloatArray) -> FloatArray:  # world (x, y, z) drawn as (z, x, y): y is up
        p = np.asarray(p, float)
        return p[..., [2, 0, 1]]

    for s, p in enumerate(model.segment_parent):
        if p >= 0:
            a, b = scene.origin[p], scene.origin[s]
            ax.plot(*up(np.stack([a, b])).T, color="0.55", lw=2.5)
    for k, col in enumerate(("tab:red", "tab:green", "tab:blue")):
        for s in range(model.n_segments):
            a = scene.origin[s]
            b = a + 0.12 * scale * scene.rotation[s][:, k]
            ax.plot(*up(np.stack([a, b])).T, color=col, lw=1)
    for p, a in zip(scene.hinge_point, scene.hinge_axis, strict=True):
        ax.plot(*up(np.stack([p - 0.35 * scale * a, p + 0.35 * scale * a])).T, "k--", lw=1.2)
    cmap = None
    norm = None
    if colour is not None:
        cmap = mpl.colormaps[_MPL_SCALE[colour.scale]]
        norm = mpl.colors.Normalize(colour.lo, colour.hi)
    for mg in scene.muscles:
        v = float(values[0][model.muscle_index[mg.name]])
        col = "tab:purple" if cmap is None or not math.isfinite(v) else cmap(norm(v))
        ax.plot(*up(mg.path).T, color=col, lw=2.2)
        for arc in mg.arcs:
            ax.plot(*up(arc).T, color="tab:cyan", lw=4, alpha=0.8)
        if len(mg.points):
            ax.scatter(*up(mg.points[~mg.conditional]).T, s=6, color="0.2", depthshade=False)
            if mg.conditional.any():
                ax.scatter(*up(mg.points[mg.conditional]).T, s=12, color="tab:orange",
                           depthshade=False)
        if len(mg.path):
            ax.text(*up(mg.path[-1]), mg.name, fontsize=7)
    for w in scene.surfaces:
        poly = Poly3DCollection(up(w.vertices)[w.triangles], alpha=0.35 if w.kind == "bone" else 0.18, lw=0,
                                facecolor={"cylinder": "y", "bone": "0.75"}.get(w.kind, "tab:brown"))
        ax.add_collection3d(poly)
    pts = up(_focus(scene))
    centre, half = pts.mean(0), max(float(np.max(np.ptp(pts, 0))) / 2, 1e-3) * 1.1
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("z (m)")
    ax.set_ylabel("x (m)")
    ax.set_zlabel("y (m), up")
    ax.view_init(elev=elev, azim=azim)
    pose = ", ".join(f"{n} {float(v):.0f}" for n, v in zip(model.coordinate_names,
                                                            model.to_display(scene.q), strict=True))
    import textwrap

    heading = title if title is not None else f"{model.name}: {pose}"
    ax.set_title("\n".join(textwrap.wrap(heading, 90)), fontsize=9)
    if cmap is not None:
        fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.6,
                     label=colour.label)
    if path is not None:
        from carpus.io import save_figure

        save_figure(fig, path)
    return fig
