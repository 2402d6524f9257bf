"""Excitation groups → muscles (paper Table I) and the default wrist MTU table (spec 2.8)."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError

__all__ = ["MTU_NAMES", "TABLE_I", "GroupMapping", "default_mtu_table", "STRENGTH_GROUPS"]

#: The six MTUs of the CEINMS wrist model, in the CSV order.
MTU_NAMES = ("ECRL", "ECRB", "ECU", "FCR", "FCU", "FDSR")
#: Table I of the paper: CST_FLE drives the flexors, CST_EXT the extensors.
TABLE_I = {"CST_FLE": ("FCR", "FCU", "FDSR"), "CST_EXT": ("ECRL", "ECRB", "ECU")}
#: Strength-coefficient sharing (spec 2.6 [DEFAULT]).
STRENGTH_GROUPS = {"flexors": ("FCR", "FCU", "FDSR"), "extensors": ("ECRL", "ECRB", "ECU")}


@dataclass(frozen=True, slots=True, kw_only=True)
class GroupMapping:
    """Which excitation group drives which muscle; every muscle of a group gets its excitation.

    Attributes
    ----------
    groups : mapping group name → tuple of muscle names (default Table I).
    """

    groups: Mapping[str, tuple[str, ...]] = field(default_factory=lambda: dict(TABLE_I))

    def __post_init__(self) -> None:
        clean = {str(g): tuple(str(m) for m in ms) for g, ms in self.groups.items()}
        seen: dict[str, str] = {}
        for g, ms in clean.items():
            if not ms:
                raise CarpusError(f"mapping: group {g!r} drives no muscle")
            for m in ms:
                if m in seen:
                    raise CarpusError(f"mapping: muscle {m!r} is in groups {seen[m]!r} and {g!r}")
                seen[m] = g
        object.__setattr__(self, "groups", clean)

    @property
    def group_names(self) -> tuple[str, ...]:
        """Group names in order."""
        return tuple(self.groups)

    def group_of(self, muscle: str) -> str:
        """The group driving ``muscle``."""
        for g, ms in self.groups.items():
            if muscle in ms:
                return g
        raise CarpusError(f"mapping: no group drives muscle {muscle!r}")

    def matrix(self, muscles: Sequence[str]) -> NDArray[np.float64]:
        """(n_groups, n_mus) 0/1 matrix, ``e_muscles = e_groups @ matrix``.

        Raises
        ------
        CarpusError
            A mapped muscle that is not among ``muscles`` (unknown muscle), or a
            muscle that no group drives.
        """
        muscles = tuple(muscles)
        out = np.zeros((len(self.groups), len(muscles)))
        for gi, (g, ms) in enumerate(self.groups.items()):
            for m in ms:
                if m not in muscles:
                    raise CarpusError(f"mapping: unknown muscle {m!r} in group {g!r}; "
                                      f"known: {', '.join(muscles)}")
                out[gi, muscles.index(m)] = 1.0
        missing = [m for m, c in zip(muscles, out.sum(axis=0), strict=True) if c == 0]
        if missing:
            raise CarpusError(f"mapping: no group drives {', '.join(missing)}")
        return out

    def to_dict(self) -> dict[str, list[str]]:
        """JSON-ready form."""
        return {g: list(ms) for g, ms in self.groups.items()}


def default_mtu_table() -> list[dict[str, str]]:
    """Rows of ``emg/data/ceinms_wrist_mtu_defaults.csv`` (MoBL-ARMS values, spec 2.8)."""
    text = resources.files("carpus.emg").joinpath("data/ceinms_wrist_mtu_defaults.csv").read_text(
        encoding="utf-8")
    return list(csv.DictReader(text.splitlines()))
