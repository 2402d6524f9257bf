"""Exceptions raised by carpus.

Every error a user can cause (bad spec, bad file, bad CLI argument) derives from
:class:`CarpusError`, so that the CLI can print one line and exit with code 2.
"""

from __future__ import annotations

__all__ = ["CarpusError", "SpecError", "FileFormatError", "UnknownNameError"]


class CarpusError(ValueError):
    """Base class of every user-facing carpus error."""


class SpecError(CarpusError):
    """A model specification is inconsistent; the message names the item."""


class UnknownNameError(CarpusError, KeyError):
    """A name (model, coordinate, muscle, segment) does not exist; lists the valid ones."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class FileFormatError(CarpusError):
    """A file could not be read; the message names the file, the field and the value."""


def unknown(kind: str, name: str, available: object) -> UnknownNameError:
    """Build an :class:`UnknownNameError` listing the available names."""
    names = ", ".join(sorted(str(a) for a in available))  # type: ignore[union-attr]
    return UnknownNameError(f"unknown {kind} {name!r}; available: {names}")
