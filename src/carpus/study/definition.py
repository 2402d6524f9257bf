"""Study definitions: a TOML file parsed into frozen records.

A study names a workflow (``tremor``, ``static-opt`` or ``emg``), its base model and
settings, the parameters to vary with their distributions, the design (Latin
hypercube, scrambled Sobol' or a Saltelli design for Sobol' indices) with a seed,
and the chunk size. Example (``examples/study_tremor.toml``)::

    [study]
    name = "tremor-damping"
    workflow = "tremor"            # "tremor", "static-opt" or "emg"
    samples = 64                   # saltelli: base samples N, runs N (d + 2)
    method = "lhs"                 # "lhs", "sobol" or "saltelli"
    seed = 1
    chunk_size = 16                # samples per task (one vectorised batch)

    [settings]                     # workflow settings, see carpus.study.workflows
    duration = 2.0

    [parameters]
    "tremor.B_FE" = { dist = "uniform", low = 0.01, high = 0.3 }
    "tremor.tau_act" = { dist = "normal", mean = 0.04, sd = 0.005, low = 0.01 }
    "tremor.Fmax_FCU" = { dist = "lognormal", median = 102.6, sigma = 0.1 }
    "tremor.vmax" = { dist = "choice", values = [8.0, 10.0, 12.0] }

    [outputs]
    names = ["dominant_frequency_hz.flexion", "rms_deg.flexion"]   # default: all

Parameter paths are ``group.name`` (``group.name.sub`` nowhere): the groups of each
workflow are listed by :func:`carpus.study.workflows.parameter_paths` and an unknown
path is an error listing the valid ones. Values are SI units and radians, as in the
compiled model.

Distributions (``dist``):

* ``uniform``: ``low < high``, both finite.
* ``normal``: ``mean``, ``sd > 0``; optional truncation ``low``/``high``
  (``low < high``), sampled with the truncated-normal inverse CDF.
* ``lognormal``: ``log X ~ N(log median, sigma^2)``, ``median > 0``, ``sigma > 0``.
* ``choice``: ``values``, a non-empty list of numbers or of dataset names (strings,
  for ``dataset.*`` paths), each equally likely.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from carpus.errors import CarpusError

__all__ = [
    "Distribution",
    "Parameter",
    "StudyDefinition",
    "read_study",
    "parse_study",
    "WORKFLOWS",
    "METHODS",
]

WORKFLOWS = ("tremor", "static-opt", "emg")
#: Base model of each workflow when [model] gives no name (emg: none, the subject's).
DEFAULT_MODEL = {"tremor": "yao2012", "static-opt": "monsabert2018", "emg": ""}
METHODS = ("lhs", "sobol", "saltelli")
DISTRIBUTIONS = ("uniform", "normal", "lognormal", "choice")
_KEYS = {
    "uniform": ({"low", "high"}, set()),
    "normal": ({"mean", "sd"}, {"low", "high"}),
    "lognormal": ({"median", "sigma"}, set()),
    "choice": ({"values"}, set()),
}


def _num(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CarpusError(f"{where}: {key} must be a number; got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise CarpusError(f"{where}: {key} must be finite; got {value!r}")
    return v


@dataclass(frozen=True, slots=True, kw_only=True)
class Distribution:
    """A one-dimensional distribution, sampled through its inverse CDF.

    Attributes
    ----------
    kind : "uniform", "normal", "lognormal" or "choice"
    low, high : float or None
        Bounds (uniform), or optional truncation (normal).
    mean, sd : float or None
        Normal mean and standard deviation.
    median, sigma : float or None
        Log-normal median and standard deviation of ``log X``.
    values : tuple of float or of str
        The choices (choice).
    """

    kind: Literal["uniform", "normal", "lognormal", "choice"]
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    sd: float | None = None
    median: float | None = None
    sigma: float | None = None
    values: tuple[float, ...] | tuple[str, ...] = ()

    @property
    def categorical(self) -> bool:
        """True for a choice among names (stored as the index of the choice)."""
        return self.kind == "choice" and bool(self.values) and isinstance(self.values[0], str)

    def ppf(self, u: Any) -> Any:
        """Inverse CDF at ``u`` in (0, 1): float64 array of values (choice: the value,
        or the index of the name for a categorical choice)."""
        import numpy as np
        from scipy import stats

        u = np.clip(np.asarray(u, dtype=np.float64), 1e-12, 1.0 - 1e-12)
        if self.kind == "uniform":
            return self.low + (self.high - self.low) * u  # type: ignore[operator]
        if self.kind == "normal":
            if self.low is None and self.high is None:
                return stats.norm.ppf(u, loc=self.mean, scale=self.sd)
            a = -np.inf if self.low is None else (self.low - self.mean) / self.sd  # type: ignore[operator]
            b = np.inf if self.high is None else (self.high - self.mean) / self.sd  # type: ignore[operator]
            return stats.truncnorm.ppf(u, a, b, loc=self.mean, scale=self.sd)
        if self.kind == "lognormal":
            return self.median * np.exp(self.sigma * stats.norm.ppf(u))  # type: ignore[operator]
        k = np.minimum((u * len(self.values)).astype(np.int64), len(self.values) - 1)
        if self.categorical:
            return k.astype(np.float64)
        return np.asarray(self.values, dtype=np.float64)[k]

    @classmethod
    def from_table(cls, where: str, table: Any) -> Distribution:
        """Parse and check ``{dist = ..., ...}``; bad keys or bounds name ``where``."""
        if not isinstance(table, Mapping):
            raise CarpusError(f"{where}: expected a table like {{ dist = \"uniform\", low = 0, "
                              f"high = 1 }}; got {table!r}")
        kind = table.get("dist")
        if kind not in DISTRIBUTIONS:
            raise CarpusError(f"{where}: unknown distribution {kind!r}; available: "
                              f"{', '.join(DISTRIBUTIONS)}")
        required, optional = _KEYS[kind]
        keys = set(table) - {"dist"}
        missing = sorted(required - keys)
        extra = sorted(keys - required - optional)
        if missing:
            raise CarpusError(f"{where}: {kind} needs {', '.join(missing)}")
        if extra:
            raise CarpusError(f"{where}: unknown key(s) {', '.join(extra)} for {kind}; expected "
                              f"{', '.join(sorted(required | optional))}")
        if kind == "choice":
            vals = table["values"]
            if not isinstance(vals, list) or not vals:
                raise CarpusError(f"{where}: choice needs a non-empty list of values")
            if all(isinstance(v, str) for v in vals):
                return cls(kind=kind, values=tuple(vals))
            return cls(kind=kind, values=tuple(_num(where, "values", v) for v in vals))
        nums = {k: _num(where, k, table[k]) for k in keys}
        d = cls(kind=kind, **nums)
        if kind == "uniform" and not d.low < d.high:  # type: ignore[operator]
            raise CarpusError(f"{where}: uniform needs low < high; got low = {d.low:g}, high = {d.high:g}")
        if kind == "normal":
            if not d.sd > 0:  # type: ignore[operator]
                raise CarpusError(f"{where}: normal needs sd > 0; got {d.sd:g}")
            if d.low is not None and d.high is not None and not d.low < d.high:
                raise CarpusError(f"{where}: normal truncation needs low < high; got low = "
                                  f"{d.low:g}, high = {d.high:g}")
        if kind == "lognormal":
            if not d.median > 0:  # type: ignore[operator]
                raise CarpusError(f"{where}: lognormal needs median > 0; got {d.median:g}")
            if not d.sigma > 0:  # type: ignore[operator]
                raise CarpusError(f"{where}: lognormal needs sigma > 0; got {d.sigma:g}")
        return d

    def support(self) -> tuple[float, float]:
        """(lowest, highest) value that can be drawn (quantiles 1e-12 for unbounded tails)."""
        lo, hi = self.ppf([0.0, 1.0])
        return float(lo), float(hi)


@dataclass(frozen=True, slots=True, kw_only=True)
class Parameter:
    """A varied quantity: its path (e.g. ``pcsa.ECU``) and distribution."""

    path: str
    distribution: Distribution


@dataclass(frozen=True, slots=True, kw_only=True)
class StudyDefinition:
    """A parsed, checked study.

    Attributes
    ----------
    name : str
    workflow : "tremor", "static-opt" or "emg"
    samples : int
        Number of samples (lhs, sobol); base samples ``N`` for saltelli, which runs
        ``N (d + 2)`` evaluations.
    method : "lhs", "sobol" or "saltelli"
    seed : int
    chunk_size : int
        Samples per task; each task is one vectorised batch.
    model : str
        Base model name (default ``yao2012`` for tremor, ``monsabert2018`` for static-opt,
        ``""`` for emg, whose kinematics come from the subject).
    model_options : mapping
        Builder options of the base model (``carpus.load_model(model, **options)``).
    settings : mapping
        Workflow settings (see :mod:`carpus.study.workflows`).
    parameters : tuple of Parameter
    outputs : tuple of str or None
        Outputs to keep; None keeps all of the workflow's.
    """

    name: str
    workflow: Literal["tremor", "static-opt", "emg"]
    samples: int
    method: Literal["lhs", "sobol", "saltelli"] = "lhs"
    seed: int = 0
    chunk_size: int = 64
    model: str = ""
    model_options: Mapping[str, Any] = field(default_factory=dict)
    settings: Mapping[str, Any] = field(default_factory=dict)
    parameters: tuple[Parameter, ...] = ()
    outputs: tuple[str, ...] | None = None

    @property
    def parameter_paths(self) -> tuple[str, ...]:
        """Paths in column order."""
        return tuple(p.path for p in self.parameters)

    @property
    def n_runs(self) -> int:
        """Model evaluations: ``samples``, or ``samples (d + 2)`` for saltelli."""
        d = len(self.parameters)
        return self.samples * (d + 2) if self.method == "saltelli" else self.samples

    @property
    def n_chunks(self) -> int:
        """Number of chunks (the last one may be shorter)."""
        return -(-self.n_runs // self.chunk_size)

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-serialisable form (also the input of the fingerprint)."""
        d = asdict(self)
        d["model_options"] = dict(self.model_options)
        d["settings"] = dict(self.settings)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> StudyDefinition:
        """Inverse of :meth:`to_dict` (used to reopen a study folder)."""
        d = dict(data)
        d["parameters"] = tuple(
            Parameter(path=p["path"], distribution=Distribution(**{
                **p["distribution"], "values": tuple(p["distribution"].get("values", ()))}))
            for p in d.get("parameters", ()))
        if d.get("outputs") is not None:
            d["outputs"] = tuple(d["outputs"])
        return cls(**d)

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON form: two definitions with the same samples and
        settings have the same fingerprint, whatever the TOML formatting."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), default=list)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _int(where: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise CarpusError(f"{where} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def parse_study(data: Mapping[str, Any], source: str = "study") -> StudyDefinition:
    """Check a decoded TOML document and build a :class:`StudyDefinition`.

    Raises
    ------
    CarpusError
        Missing or unknown keys, an unknown workflow, method, distribution or
        parameter path (the message lists the valid ones), invalid bounds.
    """
    from carpus.study.workflows import check_definition

    known = {"study", "model", "settings", "parameters", "outputs"}
    extra = sorted(set(data) - known)
    if extra:
        raise CarpusError(f"{source}: unknown section(s) {', '.join(extra)}; expected "
                          f"{', '.join(sorted(known))}")
    st = data.get("study")
    if not isinstance(st, Mapping):
        raise CarpusError(f"{source}: missing [study] section")
    st_keys = {"name", "workflow", "samples", "method", "seed", "chunk_size"}
    extra = sorted(set(st) - st_keys)
    if extra:
        raise CarpusError(f"{source}: [study]: unknown key(s) {', '.join(extra)}; expected "
                          f"{', '.join(sorted(st_keys))}")
    workflow = st.get("workflow")
    if workflow not in WORKFLOWS:
        raise CarpusError(f"{source}: [study] workflow must be one of {', '.join(WORKFLOWS)}; "
                          f"got {workflow!r}")
    method = st.get("method", "lhs")
    if method not in METHODS:
        raise CarpusError(f"{source}: [study] method must be one of {', '.join(METHODS)}; got {method!r}")
    if "samples" not in st:
        raise CarpusError(f"{source}: [study] needs samples")
    samples = _int(f"{source}: [study] samples", st["samples"], 1)
    seed = _int(f"{source}: [study] seed", st.get("seed", 0), 0)
    chunk = _int(f"{source}: [study] chunk_size", st.get("chunk_size", 64), 1)
    if method == "sobol" and samples & (samples - 1):
        raise CarpusError(f"{source}: [study] method 'sobol' needs samples to be a power of 2 "
                          f"(balance of Sobol' points); got {samples}")
    model = data.get("model", {})
    if not isinstance(model, Mapping):
        raise CarpusError(f"{source}: [model] must be a table")
    model = dict(model)
    model_name = str(model.pop("name", DEFAULT_MODEL[workflow]))
    settings = data.get("settings", {})
    if not isinstance(settings, Mapping):
        raise CarpusError(f"{source}: [settings] must be a table")
    params = data.get("parameters", {})
    if not isinstance(params, Mapping) or not params:
        raise CarpusError(f"{source}: [parameters] must list at least one parameter")
    parameters = tuple(Parameter(path=str(k), distribution=Distribution.from_table(
        f"{source}: parameter {k!r}", v)) for k, v in params.items())
    outputs = data.get("outputs", {})
    if not isinstance(outputs, Mapping) or set(outputs) - {"names"}:
        raise CarpusError(f"{source}: [outputs] must be a table with the key names")
    names = outputs.get("names")
    if names is not None and (not isinstance(names, list) or not names
                              or not all(isinstance(n, str) for n in names)):
        raise CarpusError(f"{source}: [outputs] names must be a non-empty list of strings")
    definition = StudyDefinition(
        name=str(st.get("name", Path(source).stem)), workflow=workflow, samples=samples,
        method=method, seed=seed, chunk_size=chunk, model=model_name, model_options=model,
        settings=dict(settings), parameters=parameters,
        outputs=None if names is None else tuple(names))
    check_definition(definition, source)
    return definition


def read_study(path: str | Path) -> StudyDefinition:
    """Read and check a study TOML file (see the module docstring for the format)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise CarpusError(f"{p}: cannot read: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CarpusError(f"{p}: invalid TOML: {exc}") from None
    return parse_study(data, str(p))
