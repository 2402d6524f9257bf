"""How a computation reports: the status of its result, and its progress (issue 14).

Status
------
Every public result record of carpus (:class:`~carpus.optimization.StaticOptimizationResult`,
:class:`~carpus.SimulationResult`, :class:`~carpus.emg.ForwardResult`,
:class:`~carpus.emg.hdemg.DecompositionResult`, ...) says how its computation went with
the same three attributes (:class:`StatusRecord`):

``status`` : int, or int array
    One code per frame or member where there are several (per frame of a static
    optimisation or an open-loop EMG run, per member of a simulation, per grid of a
    decomposition, per muscle of an activation run, per element of a muscle-tendon
    state); a record with one outcome has a scalar. ``0`` (:data:`STATUS_OK`) is fine.
    Other codes are the record's own (its docstring lists them; records without solver
    codes of their own use :class:`StatusCode`); the message explains each.
``message`` : str, or tuple of str
    ``"ok"`` (a few records say ``"solved"``), or one line saying what went wrong; one
    per element of ``status`` (in C order, ``status.ravel()``) when ``status`` is an
    array.
``ok`` : bool
    True when every element of ``status`` is 0.

:class:`StatusMixin` gives a record ``ok`` from its ``status``; :func:`describe` turns
codes into messages.

Progress
--------
Long computations take an optional callback with ONE signature,
:class:`ProgressCallback`::

    progress(done: int, total: int, info: Mapping[str, object]) -> None

``done`` of ``total`` units (members, chunks, evaluations, candidates) are finished;
``info`` holds a few named figures of the latest step (``{"best": 0.031}``,
``{"accepted": 12}``). :class:`carpus.cli.progress.ProgressReporter` is one.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from carpus._types import IntArray

__all__ = ["STATUS_OK", "ProgressCallback", "StatusCode", "StatusMixin", "StatusRecord",
           "describe", "element_name", "finite_status"]


#: The code of a frame or member that is fine, in every record.
STATUS_OK = 0


class StatusCode(enum.IntEnum):
    """Codes of the records that have no solver codes of their own."""

    OK = 0
    #: Some output values are NaN or infinite.
    NOT_FINITE = 1
    #: An iterative solution (an equilibrium, a fit) did not converge.
    NOT_CONVERGED = 2
    #: The computation found nothing (e.g. no motor unit in a grid).
    EMPTY = 3
    #: The item was left out (e.g. a trial without a complete cycle is not scored).
    EXCLUDED = 4


#: Default words of :class:`StatusCode`; records usually say more.
STATUS_WORDS: dict[int, str] = {
    StatusCode.OK: "ok",
    StatusCode.NOT_FINITE: "non-finite values in the output",
    StatusCode.NOT_CONVERGED: "not converged",
    StatusCode.EMPTY: "nothing found",
    StatusCode.EXCLUDED: "excluded",
}


@runtime_checkable
class StatusRecord(Protocol):
    """What every result record has: ``status``, ``message`` and ``ok`` (module docstring)."""

    @property
    def status(self) -> int | IntArray: ...

    @property
    def message(self) -> str | tuple[str, ...]: ...

    @property
    def ok(self) -> bool: ...


class StatusMixin:
    """``ok`` for a record that has ``status`` (a field or a property); no fields, no slots."""

    __slots__ = ()

    @property
    def ok(self) -> bool:
        """True when every frame or member has status 0."""
        return bool(np.all(np.asarray(self.status) == STATUS_OK))  # type: ignore[attr-defined]


def describe(status: int | IntArray, words: Mapping[int, str] | None = None,
             detail: Callable[[int], str] | None = None) -> str | tuple[str, ...]:
    """Messages of ``status``: a str for a scalar, else one per element (C order).

    Parameters
    ----------
    status : int or int array of codes.
    words : code → message, over :data:`STATUS_WORDS` (so 0 reads ``"ok"`` unless
        ``words`` says otherwise); an unknown code reads ``"status <code>"``.
    detail : optional ``detail(flat_index) -> str`` appended (after ``": "``) to the
        message of every element whose status is not 0.
    """
    table = {**STATUS_WORDS, **(words or {})}
    codes = np.asarray(status)
    out = []
    for k, c in enumerate(codes.reshape(-1).tolist()):
        text = table.get(int(c), f"status {int(c)}")
        if c != STATUS_OK and detail is not None:
            more = detail(k)
            text = f"{text}: {more}" if more else text
        out.append(text)
    return out[0] if codes.ndim == 0 else tuple(out)


def element_name(k: int, shape: tuple[int, ...], what: str = "channel") -> str:
    """``"channel 3"`` (1-D) or ``"channel (1, 2)"``: the flat index ``k`` in ``shape``."""
    if not shape:
        return ""
    idx = tuple(int(i) for i in np.unravel_index(k, shape))
    return f"{what} {idx[0]}" if len(idx) == 1 else f"{what} {idx}"


def finite_status(*arrays: Any, member_axes: int = 1) -> IntArray:
    """:attr:`StatusCode.NOT_FINITE` where a member has a non-finite value, else 0.

    Parameters
    ----------
    arrays : arrays ``(n_t, *members)`` sharing their member axes (the last
        ``member_axes`` dimensions, or every dimension after the first with
        ``member_axes=-1``); ``None`` entries are skipped.
    member_axes : how many trailing axes index the members (``-1``: all but the
        first). ``0`` gives one status per element.

    Returns
    -------
    (*members) int64 array.
    """
    bad: Any = None
    for a in arrays:
        if a is None:
            continue
        x = np.asarray(a)
        keep = x.ndim - 1 if member_axes < 0 else member_axes
        axes = tuple(range(x.ndim - keep))
        b = ~np.all(np.isfinite(x), axis=axes) if axes else ~np.isfinite(x)
        bad = b if bad is None else (bad | b)
    if bad is None:
        return np.zeros((), dtype=np.int64)
    return np.where(bad, int(StatusCode.NOT_FINITE), STATUS_OK).astype(np.int64)


class ProgressCallback(Protocol):
    """The library's one progress signature: ``progress(done, total, info)``."""

    def __call__(self, done: int, total: int, info: Mapping[str, object], /) -> None: ...
