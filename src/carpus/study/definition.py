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
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from carpus.errors import CarpusError

__all__ = [
    "METHODS",
    "WORKFLOWS",
    "Distribution",
    "Parameter",
    "StudyDefinition",
    "decode_study_text",
    "parse_study",
    "parse_study_text",
    "read_study",
    "read_study_text",
]

WORKFLOWS = ("tremor", "static-opt", "emg")
#: Base model of each workflow when [model] gives no name (emg: none, the subject's).
DEFAULT_MODEL = {"tremor": "yao2012", "static-opt": "monsabert2018", "emg": ""}
METHODS = ("lhs", "sobol", "saltelli")
DISTRIBUTIONS = ("uniform", "normal", "lognormal", "choice")
#: Largest study file read (bytes): a definition is a few hundred bytes.
MAX_FILE_BYTES = 1 << 20
#: Smallest relative tolerance accepted (below it the integrator cannot progress).
MIN_RTOL = 1e-13

# ----------------------------------------------------------------------------- schema
# The document is validated with pydantic in strict mode (no str -> number coercion,
# no NaN or infinity) before any record is built; `_one_line` turns the first error
# into one line naming the file, the field and the value.
_CFG = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class _Schema(BaseModel):
    model_config = _CFG


class _Document(_Schema):
    study: dict[str, Any]
    model: dict[str, Any] = Field(default_factory=dict)
    settings: dict[str, Any] = Field(default_factory=dict)
    parameters: dict[str, Any] = Field(min_length=1)
    outputs: dict[str, Any] = Field(default_factory=dict)


class _Study(_Schema):
    name: str | None = Field(default=None, min_length=1, max_length=200)
    workflow: Literal["tremor", "static-opt", "emg"]
    samples: int = Field(ge=1)
    method: Literal["lhs", "sobol", "saltelli"] = "lhs"
    seed: int = Field(default=0, ge=0, lt=2**64)
    chunk_size: int = Field(default=64, ge=1)

    @model_validator(mode="after")
    def _sobol_power_of_two(self) -> _Study:
        if self.method == "sobol" and self.samples & (self.samples - 1):
            raise ValueError("method 'sobol' needs samples to be a power of 2 (balance of Sobol' "
                             f"points); got samples = {self.samples}")
        return self


class _Model(_Schema):
    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=False, frozen=True)
    name: str | None = Field(default=None, min_length=1)


class _Outputs(_Schema):
    names: list[Annotated[str, Field(min_length=1)]] | None = Field(default=None, min_length=1)

    @model_validator(mode="after")
    def _unique(self) -> _Outputs:
        if self.names is not None and len(set(self.names)) != len(self.names):
            raise ValueError(f"names lists an output twice: {self.names}")
        return self


class _Uniform(_Schema):
    dist: Literal["uniform"]
    low: float
    high: float

    @model_validator(mode="after")
    def _order(self) -> _Uniform:
        if not self.low < self.high:
            raise ValueError(f"uniform needs low < high; got low = {self.low:g}, high = {self.high:g}")
        return self


class _Normal(_Schema):
    dist: Literal["normal"]
    mean: float
    sd: float
    low: float | None = None
    high: float | None = None

    @model_validator(mode="after")
    def _order(self) -> _Normal:
        if not self.sd > 0:
            raise ValueError(f"normal needs sd > 0; got {self.sd:g}")
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ValueError(f"normal truncation needs low < high; got low = {self.low:g}, "
                             f"high = {self.high:g}")
        return self


class _Lognormal(_Schema):
    dist: Literal["lognormal"]
    median: float
    sigma: float

    @model_validator(mode="after")
    def _positive(self) -> _Lognormal:
        if not self.median > 0:
            raise ValueError(f"lognormal needs median > 0; got {self.median:g}")
        if not self.sigma > 0:
            raise ValueError(f"lognormal needs sigma > 0; got {self.sigma:g}")
        if not math.isfinite(self.median * math.exp(30.0 * self.sigma)):
            raise ValueError(f"lognormal median {self.median:g} with sigma {self.sigma:g} draws "
                             "values that overflow")
        return self


class _Choice(_Schema):
    dist: Literal["choice"]
    values: list[Annotated[str, Field(min_length=1)] | float] = Field(min_length=1)

    @model_validator(mode="after")
    def _homogeneous(self) -> _Choice:
        names = [isinstance(v, str) for v in self.values]
        if any(names) and not all(names):
            raise ValueError(f"choice values must be all numbers or all names; got {self.values}")
        if all(names) and len(set(self.values)) != len(self.values):
            raise ValueError(f"choice lists a name twice: {self.values}")
        return self


_DIST_ADAPTER: TypeAdapter[Any] = TypeAdapter(
    Annotated[_Uniform | _Normal | _Lognormal | _Choice, Field(discriminator="dist")])

_Positive = Annotated[float, Field(gt=0)]


class _TremorSettings(_Schema):
    duration: _Positive = 5.0
    output_step: _Positive = 0.002
    rtol: Annotated[float, Field(ge=MIN_RTOL, le=0.1)] = 1e-6
    atol: Annotated[float, Field(gt=0, le=1.0)] = 1e-6
    moment_arms: Literal["constant", "monsabert2018"] = "constant"
    start: Annotated[float, Field(ge=0)] = 0.5
    band: tuple[_Positive, _Positive] = (2.0, 15.0)

    @model_validator(mode="after")
    def _consistent(self) -> _TremorSettings:
        if not self.start < self.duration:
            raise ValueError(f"duration ({self.duration:g} s) must exceed the analysis start "
                             f"({self.start:g} s)")
        if (self.duration - self.start) / self.output_step < 8:
            raise ValueError(f"fewer than 8 output steps of {self.output_step:g} s between the "
                             f"analysis start ({self.start:g} s) and the duration "
                             f"({self.duration:g} s)")
        lo, hi = self.band
        if not lo < hi:
            raise ValueError(f"band needs low < high; got {list(self.band)}")
        return self


class _StaticSettings(_Schema):
    posture: str = "palm-down"
    amplitude_deg: Annotated[float, Field(ge=-180.0, le=180.0)] = 70.0
    rate: Annotated[float, Field(ge=1.0)] = 20.0
    jrf: bool = True
    tolerance: Annotated[float, Field(ge=1e-14, le=0.1)] = 1e-8
    batch: Literal["samples", "loop"] = "samples"


_SETTINGS: dict[str, type[_Schema]] = {"tremor": _TremorSettings, "static-opt": _StaticSettings}

_PHRASES = {
    "missing": "is required",
    "int_type": "must be an integer",
    "float_type": "must be a number",
    "finite_number": "must be finite",
    "string_type": "must be a string",
    "bool_type": "must be true or false",
    "dict_type": "must be a table",
    "model_type": "must be a table",
    "model_attributes_type": "must be a table like { dist = \"uniform\", low = 0, high = 1 }",
    "list_type": "must be a list",
    "tuple_type": "must be a list",
    "too_long": "has too many items",
}


def _field_name(loc: tuple[Any, ...]) -> str:
    # a discriminated union adds its tag to the location: drop it
    parts = [str(p) for p in loc if p not in DISTRIBUTIONS and "[" not in str(p)]
    return ".".join(parts)


def _describe(err: Mapping[str, Any]) -> str:
    kind, ctx, value = err["type"], err.get("ctx") or {}, err.get("input")
    isint = isinstance(value, int) and not isinstance(value, bool)
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}; got {value!r}"
    if kind == "union_tag_invalid":
        return (f"unknown distribution {ctx.get('tag')!r}; available: {', '.join(DISTRIBUTIONS)}")
    if kind == "union_tag_not_found":
        return f"needs dist, one of {', '.join(DISTRIBUTIONS)}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
              "less_than_equal": "<="}[kind]
        bound = next(iter(ctx.values()), "?")
        whole = isint and isinstance(bound, int)
        return f"must be {'an integer ' if whole else ''}{op} {bound}; got {value!r}"
    if kind == "too_short":
        return f"must be non-empty; got {value!r}"
    phrase = _PHRASES.get(kind)
    if phrase is None:
        return f"{err['msg'].rstrip('.')}; got {value!r}"
    return phrase if kind == "missing" else f"{phrase}; got {value!r}"


def _one_line(where: str, exc: ValidationError, section: str = "") -> str:
    """The first error of ``exc`` as ``where: [section] field message; got value``;
    unknown keys are gathered into one sentence."""
    errors = exc.errors(include_url=False)
    extra = [e for e in errors if e["type"] == "extra_forbidden"]
    head = f"{where}: {section}".rstrip()
    if extra:
        names = ", ".join(_field_name(e["loc"]) or "?" for e in extra)
        return f"{head}: unknown key(s) {names}"
    err = errors[0]
    name = _field_name(err["loc"])
    msg = _describe(err)
    if err["type"] == "missing" and err["loc"] and err["loc"][0] in DISTRIBUTIONS:
        return f"{head} {err['loc'][0]} needs {name}"
    if err["type"] == "missing":
        return f"{head} {name} {msg}".replace("  ", " ")
    return f"{head} {name} {msg}".replace("  ", " ") if name else f"{head} {msg}"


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
        """Parse and check ``{dist = ..., ...}`` against the schema; an error names ``where``."""
        try:
            t = _DIST_ADAPTER.validate_python(table)
        except ValidationError as exc:
            raise CarpusError(_one_line(where, exc)) from None
        if isinstance(t, _Choice):
            return cls(kind="choice", values=tuple(t.values))  # type: ignore[arg-type]
        return cls(**t.model_dump(exclude_none=True, exclude={"dist"}), kind=t.dist)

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


def _validate(model: type[_Schema], data: Any, where: str, section: str) -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise CarpusError(_one_line(where, exc, section)) from None


def parse_study(data: Mapping[str, Any], source: str = "study") -> StudyDefinition:
    """Check a decoded TOML document against the schema and build a :class:`StudyDefinition`.

    The sections are validated with pydantic (strict types, finite numbers, ranges,
    unknown keys), then the workflow checks its paths, outputs and parameter supports
    (:func:`carpus.study.workflows.check_definition`). Nothing is written.

    Raises
    ------
    CarpusError
        One line naming ``source``, the section, the field and the value: missing or
        unknown keys, a wrong type, a non-finite or out-of-range number, an unknown
        workflow, method, distribution or parameter path (the message lists the valid
        ones), invalid bounds, a tremor duration not beyond the analysis start.
    """
    from carpus.study.workflows import check_definition

    if not isinstance(data, Mapping):
        raise CarpusError(f"{source}: expected a TOML document; got {type(data).__name__}")
    doc = _validate(_Document, dict(data), source, "")
    st = _validate(_Study, doc.study, source, "[study]")
    model = _validate(_Model, doc.model, source, "[model]")
    workflow = st.workflow
    schema = _SETTINGS.get(workflow)
    settings = dict(doc.settings)
    if schema is not None:
        try:
            schema.model_validate(settings)
        except ValidationError as exc:
            msg = _one_line(source, exc, "[settings]")
            if "unknown key(s)" in msg:
                msg += (f" for workflow {workflow!r}; available: "
                        f"{', '.join(sorted(schema.model_fields))}")
            raise CarpusError(msg) from None
    outputs = _validate(_Outputs, doc.outputs, source, "[outputs]")
    parameters = tuple(Parameter(path=str(k), distribution=Distribution.from_table(
        f"{source}: parameter {k!r}", v)) for k, v in doc.parameters.items())
    options = {k: v for k, v in doc.model.items() if k != "name"}
    definition = StudyDefinition(
        name=st.name if st.name is not None else Path(source).stem or "study",
        workflow=workflow, samples=st.samples, method=st.method, seed=st.seed,
        chunk_size=st.chunk_size, model=model.name if model.name is not None else DEFAULT_MODEL[workflow],
        model_options=options, settings=settings, parameters=parameters,
        outputs=None if outputs.names is None else tuple(outputs.names))
    check_definition(definition, source)
    return definition


def decode_study_text(raw: bytes, source: str) -> str:
    """The text of a study file: UTF-8 without NUL bytes, at most :data:`MAX_FILE_BYTES`.

    Raises
    ------
    CarpusError
        Too large, binary, or not UTF-8 (the message gives the byte offset).
    """
    if len(raw) > MAX_FILE_BYTES:
        raise CarpusError(f"{source}: {len(raw)} bytes is too large for a study definition "
                          f"(at most {MAX_FILE_BYTES})")
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise CarpusError(f"{source}: a binary file (NUL byte at offset {nul}), "
                          "not a TOML study definition")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CarpusError(f"{source}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                          f"{exc.start}); save the study definition as UTF-8") from None


def parse_study_text(text: str, source: str = "study") -> StudyDefinition:
    """Parse the TOML ``text`` of a study definition (see :func:`parse_study`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CarpusError(f"{source}: invalid TOML: {exc}") from None
    except RecursionError:
        raise CarpusError(f"{source}: invalid TOML: nested too deeply") from None
    return parse_study(data, source)


def read_study_text(path: str | Path) -> tuple[StudyDefinition, str]:
    """Read and check a study TOML file; returns the definition and the file's text.

    Raises
    ------
    CarpusError
        The file cannot be read, is binary, not UTF-8 or not valid TOML, or fails the
        checks of :func:`parse_study`; one line naming the file.
    """
    p = Path(path)
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise CarpusError(f"{p}: cannot read: {exc.strerror or exc}") from None
    text = decode_study_text(raw, str(p))
    return parse_study_text(text, str(p)), text


def read_study(path: str | Path) -> StudyDefinition:
    """Read and check a study TOML file (see the module docstring for the format)."""
    return read_study_text(path)[0]
