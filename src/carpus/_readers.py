"""Model-file readers by file suffix: the registry through which :mod:`carpus.models`
reads a file (``load_model("arm26.osim")``) without importing :mod:`carpus.io`, a layer
above it.

The package facade (``carpus/__init__.py``, above every layer) registers the io layer's
readers as ``"module:function"`` strings, so that registering imports nothing: the
reader's module (and lxml) is imported when a file of its kind is first read. A new file
format adds its reader in ``io/`` and one :func:`register_model_reader` line there.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from carpus.errors import CarpusError

__all__ = ["ModelFileWarning", "is_model_file", "model_reader", "register_model_reader"]

_READERS: dict[str, str | Callable[[Any], Any]] = {}


class ModelFileWarning(UserWarning):
    """Base of the warnings a model-file reader gives about a file it read (a part that
    carpus cannot represent, a default it assumed); filter this class to silence them all."""


def register_model_reader(suffix: str, reader: str | Callable[[Any], Any]) -> None:
    """Read files ending in ``suffix`` (e.g. ``".osim"``, case-insensitive) with ``reader``.

    Parameters
    ----------
    suffix : str
        The file ending, with its dot.
    reader : str or callable
        ``"module:function"`` (imported on first use) or a function ``path -> ModelSpec``.
    """
    if not suffix.startswith(".") or len(suffix) < 2:
        raise CarpusError(f"register_model_reader: suffix must start with a dot; got {suffix!r}")
    _READERS[suffix.lower()] = reader


def is_model_file(name: str | Path) -> bool:
    """True when ``name`` ends in a registered suffix."""
    return Path(str(name)).suffix.lower() in _READERS


def model_reader(name: str | Path) -> Callable[[Any], Any]:
    """The reader of file ``name``, by its suffix.

    Raises
    ------
    CarpusError
        When no reader is registered for the suffix (naming the ones that are).
    """
    suffix = Path(str(name)).suffix.lower()
    reader = _READERS.get(suffix)
    if reader is None:
        known = ", ".join(sorted(_READERS)) or "none"
        raise CarpusError(f"{name}: no reader for {suffix or 'suffix-less'} files "
                          f"(registered: {known})")
    if isinstance(reader, str):
        module, _, function = reader.partition(":")
        reader = getattr(importlib.import_module(module), function)
        _READERS[suffix] = reader
    return reader
