"""OpenSim side of the coupler comparisons: set a pose as OpenSim's couplers define it.

Used by ``tests/io/test_osim_mobl.py`` and ``benchmarks/bench_osim_geometry.py`` (which
puts ``tests/`` on its path): the independent coordinates are set, then each
``CoordinateCouplerConstraint``'s dependent coordinate from its own function
(``q_d = s f(q_i)``), chains in order, without assembly.
"""

from __future__ import annotations

from typing import Any


def coupler_table(osim: Any, om: Any) -> list[tuple[str, list[str], Any, float]]:
    """``(dependent, independents, function, scale_factor)`` of each coupler of ``om``."""
    out = []
    for k in range(om.getConstraintSet().getSize()):
        c = osim.CoordinateCouplerConstraint.safeDownCast(om.getConstraintSet().get(k))
        if c is None:
            continue
        ind = c.getIndependentCoordinateNames()
        scale = osim.PropertyHelper.getValueDouble(c.getPropertyByName("scale_factor"))
        out.append((c.getDependentCoordinateName(), [ind.get(i) for i in range(ind.getSize())],
                    c.getFunction(), scale))
    return out


def set_coupled(osim: Any, coordinates: Any, state: Any, couplers: list, values: dict) -> None:
    """Set every coupled coordinate of ``state`` from ``values`` (independent coordinate
    name -> value, completed in place with the dependent ones)."""
    pending = list(couplers)
    while pending:
        for item in list(pending):
            dep, ind, f, scale = item
            if all(i in values for i in ind):
                values[dep] = scale * f.calcValue(osim.Vector([values[i] for i in ind]))
                coordinates.get(dep).setValue(state, values[dep], False)
                pending.remove(item)
