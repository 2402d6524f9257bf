"""Built-in models: data files and the builders that turn them into specs.

``load_model(name)`` compiles a built-in model; ``model_spec(name)`` gives its
editable spec; ``available_models()`` lists the names with one-line descriptions.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from carpus._readers import is_model_file, model_reader
from carpus.compiler import compile
from carpus.errors import CarpusError, unknown
from carpus.model import Model
from carpus.spec import ModelSpec

__all__ = ["available_models", "model_spec", "load_model"]


def _monsabert(**options: Any) -> ModelSpec:
    from carpus.models.monsabert2018 import Monsabert2018Settings, monsabert2018_spec

    return monsabert2018_spec(Monsabert2018Settings(**options))


_BUILDERS: dict[str, tuple[Callable[..., ModelSpec], str]] = {
    "monsabert2018": (
        _monsabert,
        "Goislard de Monsabert et al. 2018 cadaver wrist: 2 DoF, 7 muscles, wrapping cylinders",
    ),
    "yao2012": (
        lambda **options: __import__("carpus.models.yao2012", fromlist=["yao2012_spec"]).yao2012_spec(**options),
        "Yao et al. 2012 FES tremor wrist: 3 uncoupled DoF, 4 muscles, constant moment arms",
    ),
}


def _monsabert_options() -> list[str]:
    import dataclasses

    from carpus.models.monsabert2018 import Monsabert2018Settings

    return [f.name for f in dataclasses.fields(Monsabert2018Settings)]


def _yao_options() -> list[str]:
    import inspect

    from carpus.models.yao2012 import yao2012_spec

    return list(inspect.signature(yao2012_spec).parameters)


_OPTIONS: dict[str, Callable[[], list[str]]] = {"monsabert2018": _monsabert_options, "yao2012": _yao_options}


def available_models() -> dict[str, str]:
    """Built-in model names mapped to a one-line description."""
    return {name: desc for name, (_, desc) in _BUILDERS.items()}


def model_spec(name: str, **options: Any) -> ModelSpec:
    """The editable spec of built-in model ``name``, or of an OpenSim ``.osim`` file.

    Parameters
    ----------
    name : str
        A built-in name (:func:`available_models`) or a path to a model file: ``.osim``,
        or another suffix with a reader registered in :mod:`carpus._readers`.
    **options
        Keyword options of the built-in model's builder (e.g. ``wrap_rule`` of
        ``monsabert2018``); none for files.

    Returns
    -------
    ModelSpec

    Raises
    ------
    CarpusError
        For an unknown name (listing the built-in ones), an unknown option (listing the
        valid ones) or options given for a file; :class:`SpecError` for a bad option
        value; :class:`FileFormatError` for a file that cannot be read.
    """
    if is_model_file(name) or os.sep in str(name):
        if options:
            raise CarpusError(f"{name}: options {sorted(options)} apply to built-in models only")
        return model_reader(name)(name)
    try:
        builder, _ = _BUILDERS[name]
    except KeyError:
        raise unknown("model", name, _BUILDERS) from None
    valid = _OPTIONS[name]()
    bad = sorted(set(options) - set(valid))
    if bad:
        raise CarpusError(f"model {name!r}: unknown option(s) {', '.join(map(repr, bad))}; "
                          f"valid options: {', '.join(valid)}")
    return builder(**options)


def load_model(name: str, **options: Any) -> Model:
    """Compile built-in model ``name`` (or an ``.osim`` path); unknown names list the models."""
    return compile(model_spec(name, **options))
