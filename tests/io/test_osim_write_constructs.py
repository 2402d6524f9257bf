"""``write_osim`` writes OpenSim 4.5+'s ``FunctionBasedPath`` and TransformAxes driven by
several coordinates back: read -> write -> read gives the same arrays, and OpenSim 4.6
loading the written file gives the same lengths and moment arms.

The sources are ``test_osim_constructs``'s fixtures: a Moco-style ``FunctionBasedPath``
built with the opensim API (a ``MultivariatePolynomialFunction`` of 2 coordinates, order
3), and a ``CustomJoint`` whose TransformAxes take a ``MultivariatePolynomialFunction`` of
two coordinates (by hand: the API writes none). Measured: re-read lengths identical,
moment arms within 3.5e-18 m; OpenSim 4.6 on the written files within 1.7e-16 m
(lengths) and 1.2e-16 m (moment arms) of carpus.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import carpus
from carpus.geometry import functions as fn
from carpus.io.osim import OsimWarning, read_osim
from carpus.io.osim_write import OsimExportWarning, write_osim
from carpus.spec import PolynomialPathSpec
from test_osim_constructs import (
    MULTI_AXIS,
    MUSCLE,
    PIN,
    _against_opensim,
    _function_path_model,
    _model_xml,
    _osim,
    _random,
)


def _spec(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        return read_osim(path)


def _round_trip(src, dst):
    """spec of ``src``, written to ``dst``; both compiled, and the re-read spec."""
    spec = _spec(src)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimExportWarning)
        write_osim(spec, dst)
    again = _spec(dst)
    return spec, again, carpus.compile(spec), carpus.compile(again)


def _same_arrays(a, b, poses):
    assert a.coordinate_names == b.coordinate_names and a.muscle_names == b.muscle_names
    np.testing.assert_array_equal(a.coordinate_range, b.coordinate_range)
    ga, gb = carpus.path_geometry(a, poses), carpus.path_geometry(b, poses)
    np.testing.assert_allclose(gb.length, ga.length, rtol=0, atol=1e-15)  # measured 0
    np.testing.assert_allclose(gb.moment_arms, ga.moment_arms, rtol=0, atol=1e-16)  # 3.5e-18
    ka, kb = carpus.kinematics(a, poses), carpus.kinematics(b, poses)
    for s in a.segment_names:  # the bodies sit where they sat
        i, j = a.segment_names.index(s), b.segment_names.index(s)
        np.testing.assert_allclose(kb.translation[:, j], ka.translation[:, i], rtol=0, atol=1e-15)
        np.testing.assert_allclose(kb.rotation[:, j], ka.rotation[:, i], rtol=0, atol=1e-15)


def test_function_based_path_round_trip(tmp_path, monkeypatch):
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    src = tmp_path / "fbp.osim"
    _function_path_model(osim).printToXML(str(src))
    dst = tmp_path / "fbp_written.osim"
    spec, again, a, b = _round_trip(src, dst)
    (m,) = [m for m in again.muscles if m.name == "fitted"]
    assert isinstance(m.path, PolynomialPathSpec)
    assert dst.read_text().count("<FunctionBasedPath") == 1
    (m0,) = [m for m in spec.muscles if m.name == "fitted"]
    assert m.path.coordinates == m0.path.coordinates
    np.testing.assert_array_equal(m.path.exponents, m0.path.exponents)
    np.testing.assert_array_equal(m.path.coefficients, m0.path.coefficients)
    poses = _random(a, 40, seed=3, rot=1.0)
    _same_arrays(a, b, poses)
    _, _, g, lengths, arms = _against_opensim(dst, poses)
    assert np.max(np.abs(g.length - lengths)) <= 2e-15  # measured 1.7e-16 m
    assert np.max(np.abs(g.moment_arms - arms)) <= 1e-15  # measured 6.9e-17 m


def test_polynomial_path_with_sparse_terms_is_written_in_opensims_order(tmp_path, monkeypatch):
    """A carpus polynomial path lists only some terms, in any order: written as the full
    MultivariatePolynomialFunction (zeros elsewhere), it reads back as the same length."""
    osim = _osim()
    monkeypatch.chdir(tmp_path)
    src = tmp_path / "fbp.osim"
    _function_path_model(osim).printToXML(str(src))
    spec = _spec(src)
    (m,) = [m for m in spec.muscles if m.name == "fitted"]
    names = m.path.coordinates
    m.path = PolynomialPathSpec(coordinates=[names[1], names[0]],
                                exponents=[[2, 1], [0, 0], [0, 3], [1, 0]],
                                coefficients=[0.02, 0.31, -0.01, 0.05])
    dst = tmp_path / "sparse.osim"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimExportWarning)
        write_osim(spec, dst)
    a, b = carpus.compile(spec), carpus.compile(_spec(dst))
    poses = _random(a, 40, seed=4, rot=1.0)
    np.testing.assert_allclose(carpus.length(b, poses), carpus.length(a, poses), rtol=0, atol=1e-15)
    _, _, g, lengths, arms = _against_opensim(dst, poses)
    assert np.max(np.abs(g.length - lengths)) <= 2e-15  # measured 1.7e-16 m
    assert np.max(np.abs(g.moment_arms - arms)) <= 1e-15  # measured 7.5e-17 m


def test_multi_coordinate_transform_axes_round_trip(tmp_path, monkeypatch):
    _osim()
    monkeypatch.chdir(tmp_path)
    src = tmp_path / "multi.osim"
    src.write_text(_model_xml(extra_forces=MUSCLE).replace(PIN, MULTI_AXIS.replace("DIM", "2")))
    dst = tmp_path / "multi_written.osim"
    spec, again, a, b = _round_trip(src, dst)
    multi = [h for s in again.segments for h in s.hinges if getattr(h, "coordinates", ())]
    assert len(multi) == 2 and all(isinstance(h.function, fn.MultivariatePolynomial) for h in multi)
    assert sorted(tuple(h.coordinates) for h in multi) == [("q", "r"), ("r", "q")]
    poses = _random(a, 40, seed=5, rot=0.9)
    _same_arrays(a, b, poses)
    _, _, g, lengths, arms = _against_opensim(dst, poses)
    assert np.max(np.abs(g.length - lengths)) <= 1e-15  # measured 2.8e-17 m
    assert np.max(np.abs(g.moment_arms - arms)) <= 2e-15  # measured 1.2e-16 m


def test_a_multi_coordinate_axis_without_a_multivariate_polynomial_is_refused(tmp_path):
    src = tmp_path / "multi.osim"
    src.write_text(_model_xml(extra_forces=MUSCLE).replace(PIN, MULTI_AXIS.replace("DIM", "2")))
    spec = _spec(src)
    (seg,) = [s for s in spec.segments if any(getattr(h, "coordinates", ()) for h in s.hinges)]
    k = next(i for i, h in enumerate(seg.hinges) if getattr(h, "coordinates", ()))
    import dataclasses

    seg.hinges[k] = dataclasses.replace(seg.hinges[k], function=fn.Linear(slope=1.0))
    with pytest.raises(carpus.errors.SpecError, match="needs a MultivariatePolynomial of as many"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OsimExportWarning)
            write_osim(spec, tmp_path / "bad.osim")
    assert not (tmp_path / "bad.osim").exists()
