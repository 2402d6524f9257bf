"""Helpers that several ``carpus`` commands share: the console and model loading.

Command modules import these from here, never from :mod:`carpus.cli.main` (which
imports every command module to build the CLI).
"""

from __future__ import annotations

import sys
import warnings
from typing import Any

from rich.console import Console

__all__ = ["console", "load", "load_spec"]

#: Where commands print their "wrote ..." lines (stdout).
console = Console(stderr=False)


def load_spec(model: str, options: list[str] | None = None) -> Any:
    """The spec of a built-in model (with ``--option KEY=VALUE`` items) or of a model
    file, validated by compiling it; reader warnings go to stderr, one line each.

    Returns
    -------
    ModelSpec
    """
    return _quietly(model, options, compiled=False)


def load(model: str, options: list[str] | None = None) -> Any:
    """A compiled built-in model (with ``--option KEY=VALUE`` items) or model file (an
    ``.osim``); reader warnings go to stderr, one line each.

    Returns
    -------
    Model
    """
    return _quietly(model, options, compiled=True)


def _quietly(model: str, options: list[str] | None, compiled: bool) -> Any:
    from carpus.cli.parsing import parse_model_options
    from carpus.compiler import compile
    from carpus.models import model_spec

    kwargs = parse_model_options(options or [])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = model_spec(model, **kwargs)
        m = compile(spec)  # validates the spec before anything is written
    for w in caught:
        print(f"carpus: warning: {w.message}", file=sys.stderr)
    return m if compiled else spec
