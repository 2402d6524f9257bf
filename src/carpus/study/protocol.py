"""The :class:`Workflow` protocol: what a study workflow provides (issue 14).

A study workflow is one small final class beside the others (``carpus.study.tremor``,
``carpus.study.static_opt``, ``carpus.study.emg``), registered by name in
:data:`carpus.study.workflows.WORKFLOWS`; the generic code (the definition checks, the
runner, the store) only calls the methods below, so adding a workflow is one new
module and its registration, with no ``if definition.workflow == ...`` anywhere.

Contract
--------
* :meth:`Workflow.settings`: the checked ``[settings]`` with the defaults filled in.
* :meth:`Workflow.parameter_paths`: every valid parameter path.
* :meth:`Workflow.output_names`: every output column, computed **without the data**
  (no simulation, no participant recording loaded: names come from the settings,
  the base model or parameters, and file metadata), so that a definition can be
  checked and a store opened cheaply.
* :meth:`Workflow.check`: the workflow's own checks of a definition (model, settings),
  before the generic ones (paths, outputs, supports).
* :meth:`Workflow.check_sample`: apply one sample's assignments to the base, raising
  :class:`~carpus.errors.CarpusError` when the combination is invalid (used to check
  each distribution's support up front).
* :meth:`Workflow.evaluate_chunk`: the outputs of a ``(n, d)`` block of samples in one
  vectorised call: ``status`` (n,) int64 and every output (n,) float64, NaN where a
  sample failed (a failed sample never loses its chunk).
* :meth:`Workflow.sample_bytes`: an upper estimate of one sample's working memory in a
  chunk (for :func:`carpus.study.runner.estimate_resources`).

The shared helpers here (:func:`stamp`, :func:`model_options`, :func:`base_model`,
:func:`checked_settings`) keep the workflow modules free of one another.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError

__all__ = ["Workflow", "base_model", "checked_settings", "model_options", "stamp"]

FloatArray = NDArray[np.float64]


@runtime_checkable
class Workflow(Protocol):
    """What a study workflow provides (see the module docstring)."""

    #: The ``workflow = "..."`` name of the TOML definition.
    name: str

    def settings(self, definition: Any, source: str = "study") -> dict[str, Any]:
        """The checked settings with defaults filled in."""
        ...

    def parameter_paths(self, definition: Any) -> tuple[str, ...]:
        """Every valid parameter path of the workflow and its base."""
        ...

    def output_names(self, definition: Any) -> tuple[str, ...]:
        """Every output (before ``[outputs] names`` selects some), without the data."""
        ...

    def check(self, definition: Any, settings: Mapping[str, Any], source: str) -> None:
        """The workflow's own checks of ``definition`` (its model, its settings)."""
        ...

    def check_sample(self, definition: Any, assignments: tuple[tuple[str, float], ...]) -> None:
        """Raise :class:`~carpus.errors.CarpusError` if the assignments are invalid."""
        ...

    def evaluate_chunk(self, definition: Any, values: FloatArray,
                       threads: int) -> dict[str, FloatArray]:
        """``status`` and every output for the ``(n, d)`` samples ``values``."""
        ...

    def sample_bytes(self, definition: Any) -> float:
        """Upper estimate of one sample's working memory in a chunk (bytes)."""
        ...


def checked_settings(definition: Any, defaults: Mapping[str, Any],
                     source: str = "study") -> dict[str, Any]:
    """``defaults`` updated by the definition's ``[settings]``; unknown keys refused."""
    extra = sorted(set(definition.settings) - set(defaults))
    if extra:
        raise CarpusError(f"{source}: [settings]: unknown key(s) {', '.join(extra)} for workflow "
                          f"{definition.workflow!r}; available: {', '.join(sorted(defaults))}")
    return {**defaults, **dict(definition.settings)}


def stamp(name: str) -> tuple[str, int | None, int | None]:
    """``name`` with its file's modification time and size, so edited files miss the caches."""
    try:
        st = os.stat(name)
    except (OSError, ValueError, TypeError):
        return (name, None, None)
    return (name, st.st_mtime_ns, st.st_size)


def model_options(definition: Any) -> tuple[tuple[str, Any], ...]:
    """The ``[model]`` options as a sorted, hashable tuple."""
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                        for k, v in definition.model_options.items()))


def base_model(name: str, options: tuple[tuple[str, Any], ...]) -> Any:
    """The compiled base model (memoised by name, options and the file's stamp)."""
    return _base_model_cached(name, options, stamp(name))


@functools.lru_cache(maxsize=8)
def _base_model_cached(name: str, options: tuple[tuple[str, Any], ...],
                       file_stamp: tuple[Any, ...]) -> Any:
    from carpus.models import load_model

    try:
        return load_model(name, **{k: tuple(v) if isinstance(v, list) else v for k, v in options})
    except TypeError as exc:
        raise CarpusError(f"model {name!r}: bad option: {exc}") from None
