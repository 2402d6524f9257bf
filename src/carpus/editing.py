"""Validated editing of a compiled model: :func:`edit`.

``carpus.edit(model, **changes)`` returns a new :class:`carpus.Model` with some fields
changed, checked as :func:`carpus.compile` checks a spec: every array is re-frozen
(read-only), its shape must match the model's names (one entry per muscle, segment,
coordinate, ...), values must lie in the ranges ``compile`` enforces (``F_max > 0``,
``0 <= pennation < pi/2``, ``0 <= min_activation <= max_activation <= 1``, proper
rotations, ...), and a wrong one raises the same :class:`carpus.SpecError` with the
same message as ``compile`` would for the edited spec. The checks themselves live in
``Model.__post_init__`` (:mod:`carpus.model`), so ``dataclasses.replace(model, ...)``
is validated too; :func:`edit` adds what ``replace`` cannot do: per-name updates
(``max_isometric_force={"FCU": 300.0}``) and the index maps and physiology names
rebuilt when names change.

The module is ``carpus.editing`` (not ``carpus.edit``) so that the package attribute
``carpus.edit`` stays the function.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from carpus.errors import SpecError, unknown
from carpus.model import _ARRAYS, _INDEXED, Model, _index

__all__ = ["edit", "editable_fields"]

#: Index maps are derived from the name tuples; :func:`edit` rebuilds them.
_DERIVED = {index: names for names, index in _INDEXED}

#: Name tuples per leading dimension of the arrays in ``carpus.model._ARRAYS``.
_NAMES_OF = {"d": "coordinate_names", "s": "segment_names", "m": "muscle_names",
             "k": "marker_names", "f": "frame_names", "p": "posture_names"}


def editable_fields() -> tuple[str, ...]:
    """The :class:`carpus.Model` fields :func:`edit` accepts (all but the index maps)."""
    return tuple(f.name for f in dataclasses.fields(Model) if f.name not in _DERIVED)


def _by_name(model: Model, field: str, updates: Mapping[str, Any]) -> np.ndarray:
    """``model.field`` with the entries named in ``updates`` replaced (a writable copy)."""
    dims = _ARRAYS[field][1]
    names_field = _NAMES_OF.get(dims[0]) if isinstance(dims[0], str) else None
    if names_field is None:
        raise SpecError(f"edit: {field} has no per-name entries; give the whole array "
                        f"(shape {np.shape(getattr(model, field))})")
    names = getattr(model, names_field)
    kind = names_field.removesuffix("_names").replace("_", " ")
    out = np.array(getattr(model, field))
    for name, value in updates.items():
        if name not in names:
            raise unknown(f"{kind} (edit of {field})", name, names)
        try:
            out[names.index(name)] = value
        except (TypeError, ValueError):
            raise SpecError(f"edit: {field}[{name!r}] must be {out.dtype.name} of shape "
                            f"{out.shape[1:]}; got {value!r}") from None
    return out


def edit(model: Model, **changes: Any) -> Model:
    """A new model with ``changes`` applied, validated as :func:`carpus.compile` validates.

    Parameters
    ----------
    model : Model
    **changes
        Field names of :class:`carpus.Model` (:func:`editable_fields`) and their new
        values, in the model's units (SI, radians). An array field takes the whole
        array (e.g. ``max_isometric_force`` of shape ``(n_mus,)`` N) or a mapping from
        names to new entries for the arrays with one entry per named item
        (``max_isometric_force={"FCU": 300.0}``, ``segment_mass={"hand": 0.5}``).
        Changing a ``*_names`` tuple (a rename; same length) rebuilds its index map
        (and, for muscles, the physiology's names).

    Returns
    -------
    Model
        A new model; ``model`` is unchanged. Its arrays are read-only copies.

    Raises
    ------
    UnknownNameError
        An unknown field (the message lists the editable ones) or an unknown name in a
        per-name mapping (the message lists the valid names).
    SpecError
        An index map given directly (they are derived), a wrong shape (naming the
        field, the expected and the given shape), or a value out of range (the
        message :func:`carpus.compile` gives for the same value in a spec).

    Examples
    --------
    >>> import carpus
    >>> m = carpus.load_model("monsabert2018")
    >>> stronger = carpus.edit(m, max_isometric_force={"FCU": 2 * m.max_isometric_force[0]})
    >>> bool(stronger.max_isometric_force.flags.writeable)
    False
    """
    if not isinstance(model, Model):
        raise SpecError(f"edit takes a carpus Model; got {type(model).__name__}")
    fields = editable_fields()
    for key in changes:
        if key in _DERIVED:
            raise SpecError(f"edit: {key} is derived from {_DERIVED[key]}; change {_DERIVED[key]} "
                            "and it is rebuilt")
        if key not in fields:
            raise unknown("Model field (edit)", key, fields)
    out: dict[str, Any] = {}
    for key, value in changes.items():
        if key in _ARRAYS and isinstance(value, Mapping):
            value = _by_name(model, key, value)
        out[key] = value
    for names_field, index_field in _INDEXED:
        if names_field in out:
            old = getattr(model, names_field)
            new = tuple(out[names_field]) if not isinstance(out[names_field], str) else None
            if new is None or len(new) != len(old):
                raise SpecError(f"edit: {names_field} must hold {len(old)} names (a rename); got "
                                f"{out[names_field]!r:.80}")
            out[names_field] = new
            out[index_field] = _index(new)
    if "coordinate_names" in out:
        out["all_coordinate_names"] = (out["coordinate_names"]
                                       + tuple(model.all_coordinate_names[model.n_dof:]))
    if "muscle_names" in out and "physiology" not in changes:
        out["physiology"] = dataclasses.replace(model.physiology, names=out["muscle_names"])
    return dataclasses.replace(model, **out)
