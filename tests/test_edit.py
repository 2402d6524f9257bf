"""carpus.edit and validated dataclasses.replace: shapes, ranges and names are checked as
carpus.compile checks them, and every array comes back read-only."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import carpus
from carpus.errors import SpecError, UnknownNameError
from carpus.model import _ARRAYS


def _compiled_with(**muscle_changes):
    """monsabert2018 compiled from a spec whose muscles got ``muscle_changes`` (name -> fields)."""
    spec = carpus.model_spec("monsabert2018")
    for m in spec.muscles:
        for key, value in muscle_changes.get(m.name, {}).items():
            setattr(m, key, value)
    return carpus.compile(spec)


def _error(fn):
    with pytest.raises(SpecError) as info:
        fn()
    return str(info.value)


def test_a_wrong_shaped_fmax_is_refused_with_a_named_error(monsabert):
    with pytest.raises(SpecError, match=r"max_isometric_force must have shape \(7,\) \(one per muscle\); "
                       r"got \(3,\)"):
        carpus.edit(monsabert, max_isometric_force=np.ones(3))
    with pytest.raises(SpecError, match=r"max_isometric_force must have shape \(7,\)"):
        dataclasses.replace(monsabert, max_isometric_force=np.ones((7, 1)))
    with pytest.raises(SpecError, match="max_isometric_force must be numbers"):
        carpus.edit(monsabert, max_isometric_force=["a"] * 7)


def test_edited_arrays_are_read_only_copies(monsabert):
    forces = np.array(monsabert.max_isometric_force) * 2.0  # writable
    edited = carpus.edit(monsabert, max_isometric_force=forces)
    replaced = dataclasses.replace(monsabert, max_isometric_force=forces)
    for m in (edited, replaced):
        assert not m.max_isometric_force.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            m.max_isometric_force[0] = 1.0
        for name in _ARRAYS:
            assert not getattr(m, name).flags.writeable, name
    forces[0] = -5.0  # the caller's array is not the model's
    assert edited.max_isometric_force[0] == 2.0 * monsabert.max_isometric_force[0]
    assert monsabert.max_isometric_force[0] != edited.max_isometric_force[0]  # original unchanged


def test_an_edit_equals_compiling_the_edited_spec(monsabert):
    i = monsabert.muscle("FCU")
    edited = carpus.edit(monsabert, max_isometric_force={"FCU": 300.0},
                         pennation_angle={"ECRB": 0.2}, tendon_slack_length={"PL": 0.25})
    truth = _compiled_with(FCU={"max_isometric_force": 300.0}, ECRB={"pennation_angle": 0.2},
                           PL={"tendon_slack_length": 0.25})
    for name in _ARRAYS:
        np.testing.assert_array_equal(getattr(edited, name), getattr(truth, name), err_msg=name)
    assert edited.max_isometric_force[i] == 300.0
    q = np.deg2rad([[30.0, 5.0], [-40.0, -10.0]])
    np.testing.assert_array_equal(carpus.moment_arms(edited, q), carpus.moment_arms(truth, q))
    # the segment's mass, through a per-name mapping too
    spec = carpus.model_spec("monsabert2018")
    spec.segments[1].mass = 0.5
    np.testing.assert_array_equal(carpus.edit(monsabert, segment_mass={"hand": 0.5}).segment_mass,
                                  carpus.compile(spec).segment_mass)


@pytest.mark.parametrize(("field", "value"), [
    ("max_isometric_force", -1.0), ("optimal_fiber_length", 0.0), ("tendon_slack_length", -0.01),
    ("pennation_angle", 2.0), ("max_contraction_velocity", np.inf), ("min_activation", 0.5),
])
def test_out_of_range_values_give_compiles_message(monsabert, field, value):
    spec = carpus.model_spec("monsabert2018")
    spec.muscles[2].max_activation = 0.4 if field == "min_activation" else 1.0
    spec.muscles[2].min_activation = 0.0
    setattr(spec.muscles[2], field, value)
    name = spec.muscles[2].name
    expected = _error(lambda: carpus.compile(spec))
    assert name in expected
    changes = {field: {name: value}}
    if field == "min_activation":
        changes["max_activation"] = {name: 0.4}
    assert _error(lambda: carpus.edit(monsabert, **changes)) == expected


def test_names_fields_and_derived_maps(monsabert):
    with pytest.raises(UnknownNameError, match="unknown Model field .* 'F_max'; available: .*max_isometric_force"):
        carpus.edit(monsabert, F_max=np.ones(7))
    with pytest.raises(UnknownNameError, match="unknown muscle .* 'XYZ'; available: APL, ECRB"):
        carpus.edit(monsabert, max_isometric_force={"XYZ": 1.0})
    with pytest.raises(SpecError, match="muscle_index is derived from muscle_names"):
        carpus.edit(monsabert, muscle_index={})
    with pytest.raises(SpecError, match="muscle_index does not match muscle_names"):
        dataclasses.replace(monsabert, muscle_names=tuple(reversed(monsabert.muscle_names)))
    with pytest.raises(SpecError, match="duplicate muscle name 'FCU'"):
        carpus.edit(monsabert, muscle_names=("FCU",) * 7)
    renamed = carpus.edit(monsabert, muscle_names=tuple(n.lower() for n in monsabert.muscle_names),
                          name="lower")
    assert renamed.muscle("fcu") == monsabert.muscle("FCU") and renamed.physiology.names[0] == "fcu"
    q = np.deg2rad([[10.0, 0.0]])
    np.testing.assert_array_equal(carpus.length(renamed, q), carpus.length(monsabert, q))


def test_cross_checks_of_the_model(monsabert):
    with pytest.raises(SpecError, match="hinge_axis\\[0\\] must be a unit vector"):
        carpus.edit(monsabert, hinge_axis=2 * np.asarray(monsabert.hinge_axis))
    with pytest.raises(SpecError, match="segment_parent\\[1\\] = 1 must be -1"):
        carpus.edit(monsabert, segment_parent=np.array([-1, 1]))
    with pytest.raises(SpecError, match="path sets must answer for each of the 7 muscles once"):
        carpus.edit(monsabert, paths=())
    with pytest.raises(SpecError, match="gravity .* does not point along posture 'palm-down'"):
        carpus.edit(monsabert, gravity=-np.asarray(monsabert.gravity))
    with pytest.raises(SpecError, match="a parameter is not finite: gravity\\[1\\] = nan"):
        carpus.edit(monsabert, gravity=np.array([0.0, np.nan, 0.0]))
    # zero gravity (a weightless check) stays allowed
    assert carpus.edit(monsabert, gravity=np.zeros(3)).gravity.tolist() == [0.0, 0.0, 0.0]
