"""Dataset variants: swapped PCSAs and moment-arm regressions, and the CSV readers (carpus.io.validate) that feed them."""

from __future__ import annotations

import numpy as np
import pytest

import carpus
from carpus.io.validate import read_moment_arm_csv, read_pcsa_csv
from carpus.models.variants import (
    fit_moment_arm_polynomials,
    lemay_crago_placeholder,
    with_moment_arm_polynomials,
    with_pcsa,
)


def test_with_pcsa_scales_strength(monsabert):
    v = with_pcsa(monsabert, {"ECU": 3.7e-4})
    i = monsabert.muscle("ECU")
    assert v.pcsa[i] == 3.7e-4 and v.max_isometric_force[i] == pytest.approx(129.5)
    assert v.max_isometric_force[0] == monsabert.max_isometric_force[0]
    with pytest.raises(carpus.CarpusError, match="PCSA of 'ECU' must be > 0"):
        with_pcsa(monsabert, {"ECU": -1.0})


def test_regression_variant_has_exactly_the_given_moment_arms():
    spec = carpus.model_spec("monsabert2018")
    coefs = lemay_crago_placeholder()
    v = with_moment_arm_polynomials(spec, coefs)
    a = np.linspace(-1.0, 1.0, 25)
    q = np.column_stack([a, np.zeros_like(a)])
    arms = carpus.moment_arms(v, q)
    for name, c in coefs.items():
        np.testing.assert_allclose(arms[:, v.muscle(name), 0], np.polynomial.polynomial.polyval(a, c["flexion"]),
                                   atol=1e-14)
    # Lengths agree with the geometry at the reference pose, and FCU keeps its fitted geometry.
    base = carpus.compile(spec)
    np.testing.assert_allclose(carpus.length(v, np.zeros(2)), carpus.length(base, np.zeros(2)), atol=1e-14)
    fcu = v.muscle("FCU")
    # A 5th-order fit of FCU's geometric arm (which has wrap kinks) stays within 2.5 mm.
    assert np.abs(arms[:, fcu, 0] - carpus.moment_arms(base, q)[:, fcu, 0]).max() < 2.5e-3


def test_polynomial_fit_reproduces_smooth_moment_arms(monsabert):
    fits = fit_moment_arm_polynomials(monsabert, degree=5)
    x = np.linspace(-0.3, 0.3, 11)
    q = np.column_stack([np.zeros_like(x), x])
    got = np.polynomial.polynomial.polyval(x, fits["APL"]["deviation"])
    np.testing.assert_allclose(got, carpus.moment_arms(monsabert, q)[:, monsabert.muscle("APL"), 1], atol=5e-4)


def test_csv_readers_name_file_line_and_value(tmp_path, monsabert):
    good = tmp_path / "pcsa.csv"
    good.write_text("muscle,pcsa_cm2\nECU,3.7\nECRB,2.2\n")
    assert read_pcsa_csv(good, monsabert.muscle_names) == {"ECU": pytest.approx(3.7e-4), "ECRB": pytest.approx(2.2e-4)}
    bad = tmp_path / "bad.csv"
    bad.write_text("muscle,pcsa_cm2\nECU,3.7\nBICEPS,2\n")
    with pytest.raises(carpus.FileFormatError, match=r"bad.csv: line 3: field 'muscle': unknown muscle 'BICEPS'"):
        read_pcsa_csv(bad, monsabert.muscle_names)
    bad.write_text("muscle,pcsa_cm2\nECU,abc\n")
    with pytest.raises(carpus.FileFormatError, match=r"line 2: field 'pcsa_cm2': 'abc' is not a number"):
        read_pcsa_csv(bad, monsabert.muscle_names)
    arms = tmp_path / "arms.csv"
    arms.write_text("muscle,coordinate,c0,c1\nFCU,flexion,0.02,0.001\nFCU,twist,0.01,0\n")
    with pytest.raises(carpus.FileFormatError, match=r"line 3: field 'coordinate': unknown coordinate 'twist'"):
        read_moment_arm_csv(arms, monsabert.muscle_names, monsabert.coordinate_names)
