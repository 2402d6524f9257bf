"""Study definitions: parsing, checks with clear errors, seeded designs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from study_helpers import static_study

from carpus.errors import CarpusError, UnknownNameError
from carpus.study.definition import parse_study, read_study
from carpus.study.sampling import draw_samples, unit_samples

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _doc(params, **study):
    return {"study": {"name": "t", "workflow": "static-opt", "samples": 8, **study},
            "parameters": params}


@pytest.mark.parametrize("name", ["study_tremor.toml", "study_static_opt.toml", "study_emg.toml"])
def test_examples_parse(name):
    d = read_study(EXAMPLES / name)
    assert d.n_runs >= d.samples and d.n_chunks >= 1
    assert d.fingerprint() == read_study(EXAMPLES / name).fingerprint()


def test_same_seed_same_samples_other_seed_differs():
    a, b = draw_samples(static_study(seed=1)), draw_samples(static_study(seed=1))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, draw_samples(static_study(seed=2)))


def test_latin_hypercube_is_stratified_and_in_bounds():
    d = static_study(samples=20)
    u = unit_samples(d)
    for k in range(u.shape[1]):  # one point per stratum in every column
        assert sorted(np.floor(u[:, k] * 20).astype(int)) == list(range(20))
    x = draw_samples(d)
    assert np.all((x[:, 0] >= 6e-4) & (x[:, 0] <= 12e-4))


def test_saltelli_layout_and_sobol_power_of_two():
    d = static_study(samples=8, method="saltelli")
    u = unit_samples(d).reshape(8, 5, 3)
    a, b = u[:, 0], u[:, 1]
    for i in range(3):
        expect = a.copy()
        expect[:, i] = b[:, i]
        assert np.array_equal(u[:, 2 + i], expect)
    with pytest.raises(CarpusError, match="power of 2"):
        static_study(samples=12, method="sobol")
    assert unit_samples(static_study(samples=16, method="sobol")).shape == (16, 3)


def test_unknown_parameter_path_lists_valid_ones():
    with pytest.raises(UnknownNameError, match=r"'pcsa.XYZ'.*moment_arm_scale.FCU.*pcsa.ECU"):
        parse_study(_doc({"pcsa.XYZ": {"dist": "uniform", "low": 1e-4, "high": 2e-4}}))
    with pytest.raises(UnknownNameError, match=r"tremor.B_FE"):
        parse_study({"study": {"name": "t", "workflow": "tremor", "samples": 4},
                     "parameters": {"tremor.nope": {"dist": "uniform", "low": 0, "high": 1}}})


@pytest.mark.parametrize("dist, match", [
    ({"dist": "uniform", "low": 2e-4, "high": 1e-4}, "low < high"),
    ({"dist": "normal", "mean": 1e-3, "sd": 0.0}, "sd > 0"),
    ({"dist": "lognormal", "median": -1.0, "sigma": 0.1}, "median > 0"),
    ({"dist": "normal", "mean": 8e-4, "sd": 3e-4}, r"can draw -0\..*invalid.*PCSA"),
    ({"dist": "beta", "a": 1}, "unknown distribution"),
    ({"dist": "uniform", "low": 1e-4}, "needs high"),
    ({"dist": "choice", "values": []}, "non-empty"),
])
def test_invalid_distributions(dist, match):
    with pytest.raises(CarpusError, match=match):
        parse_study(_doc({"pcsa.ECU": dist}))


def test_other_bad_input():
    ok = {"pcsa.ECU": {"dist": "uniform", "low": 6e-4, "high": 9e-4}}
    with pytest.raises(CarpusError, match="workflow must be one of"):
        parse_study(_doc(ok, workflow="fes"))
    with pytest.raises(CarpusError, match="samples must be an integer"):
        parse_study(_doc(ok, samples=0))
    with pytest.raises(CarpusError, match=r"\[settings\]: unknown key"):
        parse_study({**_doc(ok), "settings": {"speed": 1}})
    with pytest.raises(UnknownNameError, match="unknown output"):
        parse_study({**_doc(ok), "outputs": {"names": ["nope"]}})
    with pytest.raises(CarpusError, match="dataset takes a choice of names"):
        parse_study(_doc({"dataset.pcsa": {"dist": "uniform", "low": 0, "high": 1}}))


def test_bad_toml_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[study\n")
    with pytest.raises(CarpusError, match="invalid TOML"):
        read_study(p)
    with pytest.raises(CarpusError, match="cannot read"):
        read_study(tmp_path / "missing.toml")


def test_definition_round_trip():
    d = static_study()
    assert type(d).from_dict(d.to_dict()) == d
