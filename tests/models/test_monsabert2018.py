"""The Monsabert 2018 wrist against the paper's data and reported geometry."""

from __future__ import annotations

import numpy as np
import pytest

import carpus
from carpus.dynamics import passive_moments
from carpus.geometry.sweep import sweep_coordinate

MM = 1e-3


@pytest.fixture(scope="module")
def fe_sweep(monsabert):
    return sweep_coordinate(monsabert, "flexion", np.deg2rad(np.arange(-50, 50.25, 0.25)))


@pytest.fixture(scope="module")
def rud_sweep(monsabert):
    return sweep_coordinate(monsabert, "deviation", np.deg2rad(np.arange(-15, 15.25, 0.25)))


def by_name(model, values):
    return dict(zip(model.muscle_names, values, strict=True))


def test_joint_centre_matches_the_spec_derivation(monsabert):
    o_w = monsabert.marker_position[monsabert.marker("O_w")]
    np.testing.assert_allclose(o_w, np.array([33.02, -3.10, -2.95]) * MM, atol=0.01 * MM)


def test_strength_is_sigma_max_times_pcsa(monsabert):
    f = by_name(monsabert, monsabert.max_isometric_force)
    assert f["FCU"] == pytest.approx(255.5) and f["ECU"] == pytest.approx(311.5)
    assert by_name(monsabert, monsabert.pcsa)["PL"] == pytest.approx(1.5e-4)
    assert by_name(monsabert, monsabert.optimal_fiber_length)["ECRL"] == pytest.approx(0.086)


def test_hand_inertia_uses_de_leva_proportions(monsabert):
    hand = monsabert.segment("hand")
    assert monsabert.segment_mass[hand] == pytest.approx(0.0061 * 115)
    eig = np.sort(np.linalg.eigvalsh(monsabert.segment_inertia[hand]))
    np.testing.assert_allclose(eig, [0.824e-3, 1.348e-3, 2.020e-3], rtol=2e-3)
    com = monsabert.segment_com[hand]
    np.testing.assert_allclose(com, np.array([38.1, -68.6, -18.5]) * MM, atol=0.1 * MM)


def test_passive_moments_follow_table_1_per_radian_with_carpus_signs(monsabert):
    q = np.deg2rad([[70.0, 0.0], [-70.0, 0.0], [0.0, 20.0], [0.0, -20.0], [0.0, 0.0]])
    m = passive_moments(monsabert, q)
    assert m[0, 0] == pytest.approx(-1.06, abs=0.01)  # spec 3.7: about -1.06 N m at 70 deg flexion
    assert m[1, 0] > 0 and m[2, 1] < 0 and m[3, 1] > 0  # always resisting
    np.testing.assert_array_equal(m[4], 0.0)
    # Ulnar deviation of 20 deg uses Table 1's "ulnar" row (M_max 10, theta_max -40, k 0.2, zeta 10).
    t = np.deg2rad(-20.0)
    table = -0.2 * t + 10 / np.exp(10) * (np.exp(10 * t / np.deg2rad(-40)) - 1)
    assert m[2, 1] == pytest.approx(-table)


def test_gravity_is_palm_down_by_default(monsabert):
    g = monsabert.gravity
    assert np.linalg.norm(g) == pytest.approx(9.81)
    assert g[2] > 9.7  # toward the palmar side (+Z)


def test_wrap_switch_rule_is_available():
    both = carpus.load_model("monsabert2018")
    switch = carpus.load_model("monsabert2018", wrap_rule="switch")
    q = np.deg2rad([[30.0, 0.0], [-30.0, 0.0]])
    assert np.all(carpus.length(switch, q) <= carpus.length(both, q) + 1e-15)
    with pytest.raises(carpus.SpecError, match="wrap_rule"):
        carpus.load_model("monsabert2018", wrap_rule="sometimes")


def test_length_has_no_jump_over_the_paper_task_except_the_known_fcu_step(monsabert):
    q = np.column_stack([np.deg2rad(np.linspace(-70, 70, 5601)), np.zeros(5601)])
    step = np.abs(np.diff(carpus.length(monsabert, q), axis=0))
    others = [i for i, n in enumerate(monsabert.muscle_names) if n != "FCU"]
    assert step[:, others].max() < 0.05 * MM  # per 0.025 deg
    # FCU's insertion enters its 4-mm C_flex cylinder at 65.7 deg of flexion (a Table-7
    # oddity, spec 3.12.3): the wrap then stops, as in OpenSim, and the length steps.
    fcu = step[:, monsabert.muscle("FCU")]
    jump = np.flatnonzero(fcu > 0.05 * MM)
    assert len(jump) == 1 and 65.5 < np.rad2deg(q[jump[0], 0]) < 66.0


# --- Validation against the paper (Monsabert 2018, Results; spec 4.3) -----------------
# FE over 100 deg (-50..50), RUD over 30 deg (-15..15). See README "Validation".


def test_fe_excursions_match_the_paper(monsabert, fe_sweep):
    exc = by_name(monsabert, fe_sweep.total_excursion() / MM)
    assert min(exc, key=exc.get) == "ECU"
    assert exc["ECU"] == pytest.approx(6.4, rel=0.25)
    assert exc["FCU"] == pytest.approx(33.2, rel=0.25)
    assert max(exc.values()) == pytest.approx(33.2, rel=0.25)


def test_fe_moment_arms_match_the_paper(monsabert, fe_sweep):
    arms = np.abs(fe_sweep.moment_arms[:, :, 0]) / MM
    lo, hi = by_name(monsabert, arms.min(axis=0)), by_name(monsabert, arms.max(axis=0))
    assert min(lo, key=lo.get) == "ECU" and lo["ECU"] == pytest.approx(3.0, rel=0.25)
    assert max(hi, key=hi.get) == "PL" and hi["PL"] == pytest.approx(29.5, rel=0.25)


def test_rud_excursions_match_the_paper_where_defensible(monsabert, rud_sweep):
    exc = by_name(monsabert, rud_sweep.total_excursion() / MM)
    assert max(exc.values()) == pytest.approx(13.8, rel=0.25)
    # FCR is the smallest, as in the paper, but 2.8 mm vs 4.9 mm: O_w lies 9.7 mm off the
    # RUD axis (spec 3.12.3), so this value is documented, not held to 25 %.
    assert min(exc, key=exc.get) == "FCR"


def test_rud_moment_arms_match_the_paper(monsabert, rud_sweep):
    peak = by_name(monsabert, np.abs(rud_sweep.moment_arms[:, :, 1]).max(axis=0) / MM)
    assert min(peak, key=peak.get) == "FCR" and peak["FCR"] == pytest.approx(7.2, rel=0.25)
    assert max(peak.values()) == pytest.approx(30.9, rel=0.25)
    assert peak["APL"] == pytest.approx(30.9, rel=0.25)


def test_geometry_agrees_with_the_independent_trial_implementation(monsabert, fe_sweep, rud_sweep):
    """Spec 3.12.3 reports a separate numpy implementation of the same rules (mm)."""
    fe = by_name(monsabert, fe_sweep.total_excursion() / MM)
    rud = by_name(monsabert, rud_sweep.total_excursion() / MM)
    arms = np.abs(fe_sweep.moment_arms[:, :, 0]) / MM
    for got, want in [(fe["ECU"], 7.0), (fe["FCU"], 34.0), (fe["PL"], 36.5), (arms.min(), 2.6),
                      (arms.max(), 28.2), (rud["FCR"], 2.8), (rud["ECU"], 16.0), (rud["ECRL"], 9.3)]:
        assert got == pytest.approx(want, abs=0.15)


@pytest.mark.parametrize(("option", "value"), [
    ("sigma_max", "abc"), ("sigma_max", -1.0), ("sigma_max", float("nan")), ("body_mass", True),
    ("cylinder_origin", (1.0, 2.0)), ("cylinder_origin", "0,0,0"), ("cylinder_origin", (0.0, 0.0, "x")),
    ("rud_through_joint_centre", "no"), ("rud_through_joint_centre", 1),
    ("hinge_order", "flexion"), ("hinge_order", ("flexion", "flexion")), ("wrap_rule", "opensimm"),
    ("mtu_parameters", "fit"), ("mtu_parameters", None),
])
def test_bad_options_are_spec_errors_naming_them(option, value):
    with pytest.raises(carpus.SpecError, match=f"monsabert2018: {option} must be"):
        carpus.load_model("monsabert2018", **{option: value})


def test_options_accept_integers_and_lists():
    a = carpus.load_model("monsabert2018", sigma_max=350000, cylinder_origin=[0, 0, 0])
    b = carpus.load_model("monsabert2018", sigma_max=3.5e5, cylinder_origin=(0.0, 0.0, 0.0))
    np.testing.assert_array_equal(a.max_isometric_force, b.max_isometric_force)


def test_unknown_options_list_the_valid_ones():
    with pytest.raises(carpus.CarpusError, match="valid options: wrap_rule, cylinder_origin"):
        carpus.load_model("monsabert2018", wraprule="both")


# --- Muscle-tendon parameters fitted to the model's own paths -------------------------
# Rule (monsabert2018_spec, "Departures"): l_ts = (L_min + L_max)/2 - l_opt cos(phi0) over
# FE -50..50 deg x RUD -15..15 deg. Checked with elastic tendons of the Thelen 2003 family
# (the Thelen2003Muscle of the .osim export), and of Millard 2012 and De Groote 2016.


def paper_grid(step: float = 2.5) -> np.ndarray:
    fe = np.deg2rad(np.arange(-50, 50 + step / 2, step))
    rud = np.deg2rad(np.arange(-15, 15 + step / 2, step))
    return np.stack(np.meshgrid(fe, rud, indexing="ij"), axis=-1)  # (41, 13, 2) rad


def elastic_forces(model, q, family: str, activation: float) -> np.ndarray:
    """Tendon forces / F_max, shape q.shape[:-1] + (n_mus,), all converged."""
    from carpus.muscles import MuscleTendonParameters, equilibrium_elastic_tendon

    params = MuscleTendonParameters.from_model(model, curves=family)
    state = equilibrium_elastic_tendon(params, carpus.length(model, q), 0.0, activation)
    assert state.converged.all()
    return state.tendon_force / model.max_isometric_force


def test_fitted_tendon_slack_lengths_are_the_shipped_csv_and_follow_the_rule(monsabert):
    from carpus.models.monsabert2018 import fit_tendon_slack_lengths, read_table
    from carpus.muscles import MuscleTendonParameters, rigid_tendon

    fitted = fit_tendon_slack_lengths()
    np.testing.assert_allclose(monsabert.tendon_slack_length,
                               [fitted[n] for n in monsabert.muscle_names], rtol=0, atol=1e-9)
    rows = {r["muscle"]: r for r in read_table("monsabert2018_fitted_tendon_slack")}
    # the shipped table's length range is the model's own over the paper's range (1-deg grid)
    lengths = carpus.length(monsabert, paper_grid(1.0)).reshape(-1, monsabert.n_muscles)
    for i, name in enumerate(monsabert.muscle_names):
        assert float(rows[name]["l_mt_min_mm"]) * MM == pytest.approx(lengths[:, i].min(), abs=1e-9)
        assert float(rows[name]["l_mt_max_mm"]) * MM == pytest.approx(lengths[:, i].max(), abs=1e-9)
    # the rule, through the muscle library's pennation model: in the middle of the range,
    # a rigid-tendon fibre is at its optimal length (l~ = 1, phi = phi0)
    mid = 0.5 * (lengths.min(axis=0) + lengths.max(axis=0))
    params = MuscleTendonParameters.from_model(monsabert, curves="thelen2003")
    state = rigid_tendon(params, mid, 0.0, 1.0)
    np.testing.assert_allclose(state.normalized_fiber_length, 1.0, atol=1e-9)
    np.testing.assert_allclose(state.pennation_angle, monsabert.pennation_angle, atol=1e-9)
    # F_max, l_opt and phi0 remain the paper's (Table 6)
    paper = carpus.load_model("monsabert2018", mtu_parameters="paper")
    for field in ("max_isometric_force", "optimal_fiber_length", "pennation_angle", "pcsa"):
        np.testing.assert_array_equal(getattr(monsabert, field), getattr(paper, field))


def test_fitted_table_header_names_the_rule():
    from importlib import resources

    path = resources.files("carpus.models") / "data" / "monsabert2018_fitted_tendon_slack.csv"
    header = [line for line in path.read_text(encoding="utf-8").splitlines() if line.startswith("#")]
    assert any("l_ts = (L_min + L_max)/2 - l_opt cos(phi0)" in line for line in header)
    assert any("FE -50..50 deg x RUD -15..15 deg" in line for line in header)


def test_paper_parameters_are_table_6():
    paper = by_name(m := carpus.load_model("monsabert2018", mtu_parameters="paper"),
                    m.tendon_slack_length / MM)
    assert paper == pytest.approx({"FCU": 239, "FCR": 209, "PL": 239, "ECU": 249, "ECRL": 234,
                                   "ECRB": 217, "APL": 169})


@pytest.mark.parametrize("family", ["thelen2003", "millard2012", "degroote2016"])
def test_fitted_muscles_stay_physiological_over_the_paper_range(monsabert, family):
    """Measured (2.5-deg grid): passive <= 0.049 (Thelen), 0.055 (Millard), 0.056 (De Groote)
    F_max; at full activation <= 0.96 F_max for all three."""
    q = paper_grid()
    passive = elastic_forces(monsabert, q, family, 0.0)
    full = elastic_forces(monsabert, q, family, 1.0)
    assert passive.max() <= 0.10, by_name(monsabert, passive.max(axis=(0, 1)))
    assert full.max() <= 1.2, by_name(monsabert, full.max(axis=(0, 1)))
    # and every muscle can still pull: measured at least 0.75 F_max somewhere (ECRL)
    assert full.max(axis=(0, 1)).min() >= 0.5


def test_paper_parameters_still_show_the_violation_the_fit_removes():
    """With Table 6's l_ts (Thelen 2003, elastic tendon) ECRB pulls 527 N = 2.43 F_max at
    neutral and half activation, and PL's passive force reaches 5.6 F_max over the range."""
    paper = carpus.load_model("monsabert2018", mtu_parameters="paper")
    half = by_name(paper, elastic_forces(paper, np.zeros(2), "thelen2003", 0.5))
    assert half["ECRB"] > 2.0
    passive = elastic_forces(paper, paper_grid(), "thelen2003", 0.0).max(axis=(0, 1))
    assert passive.max() > 5.0 * 0.10  # PL; the fitted bound is 0.10
    fitted = by_name(m := carpus.load_model("monsabert2018"),
                     elastic_forces(m, np.zeros(2), "thelen2003", 0.5))
    assert fitted["ECRB"] < 0.6


def test_fit_rejects_a_bad_grid_step():
    from carpus.models.monsabert2018 import fit_tendon_slack_lengths

    for step in (0.0, -1.0, float("nan"), True, 30.0):
        with pytest.raises(carpus.SpecError, match="step_deg must be"):
            fit_tendon_slack_lengths(step_deg=step)


def test_opensim_thelen_muscles_of_the_export_stay_physiological(tmp_path, monkeypatch):
    """OpenSim 4.6's own Thelen2003Muscle (its default constants) on the exported model
    (wrap_rule="opensim": the file's geometry is carpus's to 1e-9 m), equilibrated at
    15 poses of the paper's range. Measured: passive (a = 0.01) <= 0.038 F_max, full
    activation <= 0.954 F_max; with Table 6's l_ts ECRB is 2.49 F_max at neutral, a = 0.5."""
    osim = pytest.importorskip("opensim")
    import warnings

    from carpus.io.osim_write import OsimExportWarning, write_osim

    monkeypatch.chdir(tmp_path)  # OpenSim writes opensim.log into the working folder
    poses = np.deg2rad([(fe, rud) for fe in (-50, -25, 0, 25, 50) for rud in (-15, 0, 15)])

    def forces(mtu_parameters: str, activation: float, q: np.ndarray) -> np.ndarray:
        spec = carpus.model_spec("monsabert2018", wrap_rule="opensim", mtu_parameters=mtu_parameters)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OsimExportWarning)
            path = write_osim(spec, tmp_path / f"{mtu_parameters}.osim")
        model = carpus.compile(spec)
        om = osim.Model(str(path))
        state = om.initSystem()
        cs, ms = om.getCoordinateSet(), om.getMuscles()
        out = np.empty((len(q), model.n_muscles))
        for k, pose in enumerate(q):
            for name, v in zip(model.coordinate_names, pose, strict=True):
                cs.get(name).setValue(state, float(v), False)
                cs.get(name).setSpeedValue(state, 0.0)
            om.assemble(state)
            for i in range(ms.getSize()):
                ms.get(i).setActivation(state, activation)
            om.equilibrateMuscles(state)
            om.realizeDynamics(state)
            for i in range(ms.getSize()):
                mus = ms.get(i)
                out[k, model.muscle(mus.getName())] = mus.getTendonForce(state) / mus.getMaxIsometricForce()
        return out

    passive, full = forces("fitted", 0.01, poses), forces("fitted", 1.0, poses)
    assert passive.max() <= 0.10 and full.max() <= 1.2, (passive.max(), full.max())
    ecrb = carpus.load_model("monsabert2018").muscle("ECRB")
    assert forces("paper", 0.5, np.zeros((1, 2)))[0, ecrb] > 2.0


def test_frames_and_postures_survive_scaling(monsabert):
    """A scaled copy keeps the radius frame (origin scaled with the forearm, axes kept) and
    both postures, so its JRF limits and thumb-up gravity need no model name."""
    from carpus.models.scaling import scale

    spec = carpus.model_spec("monsabert2018")
    scaled = carpus.compile(scale(spec, {"forearm": (1.1, 0.9, 1.0), "hand": 1.05}))
    k = scaled.frame("radius")
    np.testing.assert_array_equal(scaled.frame_axes[k], monsabert.frame_axes[k])
    np.testing.assert_allclose(scaled.frame_origin[k], monsabert.frame_origin[k] * [1.1, 0.9, 1.0],
                               rtol=1e-15)
    assert scaled.posture_names == ("palm-down", "thumb-up")
    np.testing.assert_array_equal(carpus.gravity_vector(scaled, "thumb-up"),
                                  carpus.gravity_vector(monsabert, "thumb-up"))
