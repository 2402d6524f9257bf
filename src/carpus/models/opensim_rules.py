"""carpus's exact wrap cylinders restated as OpenSim wrap objects.

carpus wraps a path over its own cylinders exactly (:class:`~carpus.spec.WrapCylinderSpec`:
infinite, with a fixed side, several candidates per slot with "longest wrap wins").
OpenSim has no such object; the closest it has is a ``WrapCylinder`` with a quadrant,
applied by its own heuristic rules, one ``PathWrap`` after the other.
:func:`with_opensim_wraps` rewrites a spec into that form, so that carpus computes
the model with OpenSim's rules (:mod:`carpus.geometry.osim_wrap`) and its ``.osim``
export gives in OpenSim what carpus gives. :func:`carpus.io.osim_write.write_osim`
writes every carpus cylinder through this one mapping.

Departures from the published model
-----------------------------------
For ``monsabert2018`` this is not the paper's wrapping: OpenSim's cylinder rules are
not a geodesic, and its sequential wraps are not "the more constraining cylinder
wins". ``docs/osim_export.md`` gives the measured difference.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from carpus.errors import SpecError
from carpus.spec import ModelSpec, OsimPathWrapSpec, PointPathSpec, WrapCylinderSpec

__all__ = ["with_opensim_wraps", "opensim_cylinder", "CYLINDER_LENGTH"]

CYLINDER_LENGTH = 1.0  # m; carpus cylinders are infinite, OpenSim's have a length


def opensim_cylinder(cyl: WrapCylinderSpec) -> WrapCylinderSpec:
    """The OpenSim cylinder for a carpus one: axis z, the carpus ``side`` as its ``+x`` quadrant.

    Parameters
    ----------
    cyl : WrapCylinderSpec
        carpus's infinite cylinder (``rule="carpus"``: point and axis in its segment
        frame, m).

    Returns
    -------
    WrapCylinderSpec
        With ``rule="opensim"``: same name, segment, radius and axis; centred on ``cyl.point``; wrap-frame x
        along ``side`` made normal to the axis; length :data:`CYLINDER_LENGTH`.

    Raises
    ------
    SpecError
        If ``side`` is parallel to the axis.
    """
    z = np.asarray(cyl.axis, dtype=np.float64)
    z = z / np.linalg.norm(z)
    side = np.asarray(cyl.side, dtype=np.float64)
    x = side - (side @ z) * z
    if np.linalg.norm(x) < 1e-9:
        raise SpecError(f"wrap cylinder {cyl.name!r}: side must not be parallel to the axis")
    x /= np.linalg.norm(x)
    rotation = np.column_stack([x, np.cross(z, x), z])  # cylinder frame -> segment frame
    return WrapCylinderSpec(
        rule="opensim", name=cyl.name, segment=cyl.segment, radius=float(cyl.radius), length=CYLINDER_LENGTH,
        rotation=tuple(tuple(float(v) for v in row) for row in rotation),  # type: ignore[arg-type]
        translation=tuple(float(v) for v in cyl.point),  # type: ignore[arg-type]
        quadrant="+x",
    )


def with_opensim_wraps(spec: ModelSpec) -> tuple[ModelSpec, list[str]]:
    """``spec`` with its carpus cylinders replaced by OpenSim wrap objects and path wraps.

    Each cylinder of a wrap slot becomes one ``PathWrap`` over the path piece after
    point ``after`` (OpenSim's 1-based range ``after + 1, after + 2``), in the
    order listed. The spec is not modified.

    Parameters
    ----------
    spec : ModelSpec
        Any model; one without carpus cylinders is returned as it is.

    Returns
    -------
    ModelSpec
        The rewritten spec (no ``wrap_cylinders`` left).
    list of str
        What OpenSim's rules cannot say: several cylinders on one piece (applied one
        after the other, not "longest wins") and wrap conditions (always active).

    Raises
    ------
    SpecError
        If a cylinder's name is also an OpenSim wrap object's, or its side is parallel
        to its axis.
    """
    if not spec.wrap_cylinders and not any(
            isinstance(m.path, PointPathSpec) and m.path.wraps for m in spec.muscles):
        return spec, []
    notes: list[str] = []
    objects = [opensim_cylinder(c) for c in spec.wrap_cylinders]
    taken = {o.name for o in spec.osim_wrap_objects}
    clash = sorted(taken & {o.name for o in objects})
    if clash:
        raise SpecError(f"wrap cylinder names {clash} are also OpenSim wrap object names")
    muscles = []
    for m in spec.muscles:
        if not isinstance(m.path, PointPathSpec) or not m.path.wraps:
            muscles.append(m)
            continue
        wraps = list(m.path.osim_wraps)
        for w in m.path.wraps:
            if len(w.cylinders) > 1:
                notes.append(f"muscle {m.name!r}: {len(w.cylinders)} cylinders on one path piece are "
                             "applied one after the other in OpenSim, not 'longest wrap wins'")
            if w.conditions is not None and any(c is not None for c in w.conditions):
                notes.append(f"muscle {m.name!r}: wrap conditions are not expressible in "
                             "OpenSim; the cylinders are always active")
            wraps.extend(OsimPathWrapSpec(c, (w.after + 1, w.after + 2)) for c in w.cylinders)
        muscles.append(dataclasses.replace(m, path=dataclasses.replace(m.path, wraps=[], osim_wraps=wraps)))
    out = dataclasses.replace(spec, muscles=muscles, wrap_cylinders=[],
                              osim_wrap_objects=[*spec.osim_wrap_objects, *objects])
    return out, notes
