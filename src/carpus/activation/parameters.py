"""The Yao 2012 parameter table shipped with carpus (``activation/data/yao2012_parameters.csv``).

The table is a copy of ``shared/data/yao2012_parameters.csv`` (spec sections 1.1-1.7):
one row per symbol with its value, unit, status (``paper``, ``default``, ``guess``,
``placeholder``...) and source. The defaults of the activation, FES and passive-moment
classes are literal field defaults; the tests check that they equal this table.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from types import MappingProxyType

from carpus.errors import unknown

__all__ = ["ParameterRow", "yao2012_parameters", "yao2012_value"]


@dataclass(frozen=True, slots=True, kw_only=True)
class ParameterRow:
    """One row of the Yao 2012 table.

    ``values`` holds the numbers (several for the ``k1..k5`` rows, which the file
    separates by ``;``), in the unit of ``unit`` exactly as written in the file.
    """

    group: str
    symbol: str
    description: str
    values: tuple[float, ...]
    unit: str
    status: str
    source: str


def yao2012_parameters() -> Mapping[str, ParameterRow]:
    """All rows of the table, keyed by symbol (read-only mapping; read on each call)."""
    path = resources.files("carpus.activation") / "data" / "yao2012_parameters.csv"
    rows: dict[str, ParameterRow] = {}
    with path.open(newline="", encoding="utf-8") as fh:
        for r in csv.DictReader(fh):
            try:
                values = tuple(float(v) for v in r["value"].split(";"))
            except ValueError:
                values = ()
            rows[r["symbol"]] = ParameterRow(
                group=r["group"],
                symbol=r["symbol"],
                description=r["description"],
                values=values,
                unit=r["unit"],
                status=r["status"],
                source=r["source"],
            )
    return MappingProxyType(rows)


def yao2012_value(symbol: str) -> float | tuple[float, ...]:
    """The value of ``symbol`` (a float, or a tuple for multi-valued rows), units of the file."""
    rows = yao2012_parameters()
    if symbol not in rows:
        raise unknown("Yao 2012 parameter", symbol, rows)
    v = rows[symbol].values
    return v[0] if len(v) == 1 else v
