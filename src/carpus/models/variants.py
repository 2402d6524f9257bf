"""Dataset variants: the same model with one data source swapped (Monsabert 2018, §2.5).

* :func:`with_pcsa` replaces the PCSAs (and F_max = σ_max · PCSA), e.g. literature
  values instead of the specimen's.
* :func:`with_moment_arm_polynomials` replaces the path geometry of some muscles by
  moment-arm regressions ``r_j(q_j) = Σ_k c_jk q_j^k`` (each moment arm depends on
  its own coordinate only, as in Lemay & Crago 1996), integrated into a polynomial
  length surrogate behind the same path interface.
* :data:`LEMAY_CRAGO_FE_PLACEHOLDER` holds the FE polynomials of spec 3.10, found on
  an anonymous page and **not verified** against Lemay & Crago 1996; FCU's FE and
  every RUD polynomial are missing from it.

The user files that feed them (PCSA and moment-arm CSVs) are read by
:func:`carpus.io.validate.read_pcsa_csv` and :func:`carpus.io.validate.read_moment_arm_csv`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from carpus._types import FloatArray
from carpus.compiler import compile
from carpus.errors import CarpusError
from carpus.geometry.paths import length, moment_arms
from carpus.model import Model
from carpus.spec import ModelSpec, PolynomialPathSpec

__all__ = [
    "LEMAY_CRAGO_FE_PLACEHOLDER",
    "with_pcsa",
    "fit_moment_arm_polynomials",
    "with_moment_arm_polynomials",
    "lemay_crago_placeholder",
    "with_cylinders",
]


#: Spec 3.10 placeholder (UNVERIFIED): FE moment arm in cm, angle in rad, + = flexion,
#: coefficients of a^0 .. a^5.
LEMAY_CRAGO_FE_PLACEHOLDER: dict[str, tuple[float, ...]] = {
    "PL": (2.17, 0.91, -0.31, -0.26, 0.07, 0.04),
    "ECRB": (-1.37, 0.18, 0.21, -0.11, -0.08, 0.04),
    "FCR": (1.77, -0.081, -0.24, 0.05, 0.07, -0.02),
    "APL": (0.7, 0.39, 0.008, -0.14, -0.03, -0.04),
    "ECRL": (-1.02, 0.31, 0.12, -0.12, -0.03, 0.03),
    "ECU": (-0.57, 0.28, 0.04, -0.14, -0.02, 0.03),
}


def with_cylinders(spec: ModelSpec, suffix: str | None) -> ModelSpec:
    """``spec`` with, on each wrapped path piece, only the cylinders whose name ends in ``suffix``.

    E.g. ``"_flex"`` keeps Monsabert 2018's C_flex cylinders (one per muscle: what OpenSim
    and MuJoCo can wrap exactly as carpus does); conditions are dropped. ``None`` removes
    every wrap and cylinder. The spec is not modified.
    """
    if suffix is None:
        muscles = [dataclasses.replace(m, path=dataclasses.replace(m.path, wraps=[])) for m in spec.muscles]
        return dataclasses.replace(spec, muscles=muscles, wrap_cylinders=[])
    muscles = []
    for m in spec.muscles:
        wraps = [dataclasses.replace(w, cylinders=[c for c in w.cylinders if c.endswith(suffix)], conditions=None)
                 for w in getattr(m.path, "wraps", [])]
        if wraps:
            m = dataclasses.replace(m, path=dataclasses.replace(m.path, wraps=[w for w in wraps if w.cylinders]))
        muscles.append(m)
    return dataclasses.replace(spec, muscles=muscles)


def with_pcsa(model: Model, pcsa: Mapping[str, float], sigma_max: float = 35.0e4) -> Model:
    """A copy of ``model`` with the given PCSAs (m²) and F_max = ``sigma_max`` · PCSA (N/m²)."""
    values = np.array(model.pcsa, dtype=np.float64)
    forces = np.array(model.max_isometric_force, dtype=np.float64)
    for name, p in pcsa.items():
        i = model.muscle(name)
        if not (np.isfinite(p) and p > 0):
            raise CarpusError(f"PCSA of {name!r} must be > 0; got {p!r}")
        values[i], forces[i] = p, sigma_max * p
    values.setflags(write=False)
    forces.setflags(write=False)
    return dataclasses.replace(model, pcsa=values, max_isometric_force=forces)


def fit_moment_arm_polynomials(
    model: Model, degree: int = 5, n: int = 201
) -> dict[str, dict[str, FloatArray]]:
    """Least-squares fits ``{muscle: {coordinate: c_0..c_degree}}`` (m, rad) of the model's
    moment arms, each over its coordinate's range with the others at their defaults."""
    out: dict[str, dict[str, FloatArray]] = {m: {} for m in model.muscle_names}
    for j, name in enumerate(model.coordinate_names):
        lo, hi = model.coordinate_range[j]
        x = np.linspace(lo, hi, n)
        q = np.tile(model.coordinate_default, (n, 1))
        q[:, j] = x
        arms = moment_arms(model, q)[:, :, j]
        for i, mus in enumerate(model.muscle_names):
            out[mus][name] = np.polynomial.polynomial.polyfit(x, arms[:, i], degree)
    return out


def with_moment_arm_polynomials(
    spec: ModelSpec,
    coefficients: Mapping[str, Mapping[str, FloatArray]],
    fill_from_geometry: bool = True,
    degree: int = 5,
) -> Model:
    """Replace muscle paths by moment-arm regressions.

    Parameters
    ----------
    spec : ModelSpec
        The geometric model.
    coefficients : {muscle: {coordinate: (c_0, ..., c_k)}}
        Moment-arm polynomials in m per rad^k (``r = Σ c_k q^k``, OpenSim sign).
    fill_from_geometry : bool
        Coordinates a muscle has no regression for get a fit of its geometric moment
        arm (:func:`fit_moment_arm_polynomials`), so every muscle keeps all its
        moment arms; otherwise they are zero.

    Returns
    -------
    Model
        Every muscle with a polynomial path ``L(q) = L(0) − Σ_j Σ_k c_jk q_j^(k+1)/(k+1)``.
    """
    base = compile(spec)
    unknown = [m for m in coefficients if m not in base.muscle_index]
    if unknown:
        raise CarpusError(f"moment-arm regressions for unknown muscles: {', '.join(unknown)}; "
                          f"available: {', '.join(base.muscle_names)}")
    fits = fit_moment_arm_polynomials(base, degree) if fill_from_geometry else {}
    l0 = length(base, base.coordinate_default)
    q0 = base.coordinate_default
    new = dataclasses.replace(spec, muscles=[dataclasses.replace(m) for m in spec.muscles])
    for i, mus in enumerate(new.muscles):
        given = coefficients.get(mus.name, {})
        for c in given:
            base.coordinate(c)
        exps: list[list[int]] = [[0] * base.n_dof]
        coefs: list[float] = [float(l0[i])]
        for j, cname in enumerate(base.coordinate_names):
            c = np.asarray(given[cname] if cname in given else fits.get(mus.name, {}).get(cname, []),
                           dtype=np.float64)
            for k, ck in enumerate(c):
                # ∫_{q0}^{q} c_k x^k dx = c_k (q^{k+1} − q0^{k+1}) / (k+1)
                e = [0] * base.n_dof
                e[j] = k + 1
                exps.append(e)
                coefs.append(-float(ck) / (k + 1))
                coefs[0] += float(ck) * q0[j] ** (k + 1) / (k + 1)
        mus.path = PolynomialPathSpec(list(base.coordinate_names), exps, coefs)
    return compile(new)


def lemay_crago_placeholder() -> dict[str, dict[str, FloatArray]]:
    """:data:`LEMAY_CRAGO_FE_PLACEHOLDER` in carpus units (m per rad^k) for ``flexion``."""
    return {m: {"flexion": np.asarray(c) * 1e-2} for m, c in LEMAY_CRAGO_FE_PLACEHOLDER.items()}
