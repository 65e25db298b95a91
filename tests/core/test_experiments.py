"""The experiments of Sec. II (vocaltract.analysis.experiments): measures against independent
predictions, and the --quick CLI run on a *development* basis (random orthonormal
directions, 1 mm SDs) built here: its numbers are exercised, never reported."""

import json
import subprocess
import sys

import numpy as np
import pytest
from dev_basis import development_basis

from vocaltract.control.commands import ALL_COMMANDS, COMMANDS, CommandBasis
from vocaltract.analysis.experiments import additivity, dynamics, fibres
from vocaltract.analysis.experiments.common import load_config, relative_to_jaw

FREQ = (1.0, 3.0, 5.0)


# ----------------------------------------------------------------------------- Fig. 7

def test_direction_sd_is_zero_for_identical_and_theta_for_symmetric_spread():
    same = np.tile([[0.3e-3, -1.1e-3]], (7, 1))
    mean, sd = additivity.direction_sd_deg(same)
    assert sd == pytest.approx(0.0, abs=1e-12)
    assert mean == pytest.approx(np.degrees(np.arctan2(-1.1, 0.3)), abs=1e-9)
    # directions 170 +- 4 deg (straddling +-180: the circular mean must handle the wrap)
    ang = np.radians([174.0, 166.0])
    d = np.column_stack([np.cos(ang), np.sin(ang)]) * np.array([[2.0], [0.5]])
    mean, sd = additivity.direction_sd_deg(d)
    assert mean == pytest.approx(170.0, abs=1e-9)
    assert sd == pytest.approx(4.0, abs=1e-9)
    wrap = np.radians([178.0, -178.0])          # mean 180, SD 2 deg
    mean, sd = additivity.direction_sd_deg(np.column_stack([np.cos(wrap), np.sin(wrap)]))
    assert abs(abs(mean) - 180.0) < 1e-9 and sd == pytest.approx(2.0, abs=1e-9)


def test_linear_static_system_gives_zero_direction_sd():
    """Landmarks linear in the command amplitudes: the displacement of a step does not
    depend on the start, so every direction SD is 0 (Sec. II C's ideal additivity)."""
    rng = np.random.default_rng(3)
    base = {n: rng.normal(size=2) * 1e-2 for n in ("MN", "TT", "TB", "TD")}
    gain = {n: rng.normal(size=(2, len(ALL_COMMANDS))) * 1e-3 for n in base}

    def solve(a, q0):
        return {n: base[n] + gain[n] @ a for n in base}, None

    starts = additivity.initial_commands(6, 2.0, seed=1)
    data = additivity.trials(solve, starts, 1.5)
    for c in additivity.FIG7_ORDER:
        for n in base:
            d = data[c]["final"][n] - data[c]["initial"][n]
            assert len(d) == 6
            assert additivity.direction_sd_deg(d)[1] < 1e-9
            np.testing.assert_allclose(d[0], 1.5 * gain[n][:, COMMANDS.index(c)], atol=1e-15)


def test_initial_commands_are_seeded_and_in_range():
    a = additivity.initial_commands(50, 2.0, seed=7)
    assert a.shape == (50, 7) and np.all(np.abs(a[:, :6]) <= 2.0) and np.all(a[:, 6] == 0)
    np.testing.assert_array_equal(a, additivity.initial_commands(50, 2.0, seed=7))
    assert a[:, :6].std() > 0.9   # uniform on [-2, 2]: SD 1.15


# ----------------------------------------------------------------------------- Fig. 6

def test_pca_of_rank_one_and_of_uncorrelated_fibres():
    rng = np.random.default_rng(0)
    s = rng.normal(size=200)
    rank1 = np.outer(s, [1.0, -0.5, 2.0]) * 1e-3 + 0.05
    cum = fibres.cumulative_variance(rank1)
    assert cum[0] == pytest.approx(1.0, abs=1e-12)
    assert fibres.components_needed(cum, 0.75) == 1
    # four uncorrelated fibres of equal variance: +-1 patterns of a Hadamard matrix
    h = np.array([[1, 1, 1, 1], [1, -1, 1, -1], [1, 1, -1, -1], [1, -1, -1, 1]], float)
    x = np.vstack([h, -h]) * 1e-3
    cum = fibres.cumulative_variance(x)
    np.testing.assert_allclose(cum, [0.25, 0.5, 0.75, 1.0], atol=1e-12)
    assert fibres.components_needed(cum, 0.75) == 3
    per = fibres.analyse(np.hstack([rank1[:8], x]), ["A"] * 3 + ["B"] * 4, ["A", "B"], 0.75)
    assert per["A"]["components"] == 1 and per["B"]["fibres"] == 4


# ----------------------------------------------------------------------------- Figs. 8-10

def _cfg():
    return {"window_s": [1.0, 5.0], "trend": True, "n_harmonics": 5,
            "min_amplitude_m": 1e-5}


@pytest.mark.parametrize("f", FREQ)
def test_analysis_recovers_a_known_delay_and_the_first_order_phase(f):
    """Reference: the triangle command. Responses: (a) the command delayed by tau (lag
    360 f tau), (b) the same, inverted, with a negative static sign (same lag), (c) the
    steady state of a first-order lag T x' = u - x to the band-limited triangle, whose
    fundamental lags by atan(2 pi f T) exactly."""
    dt, tau, big_t = 0.005, 0.013, 0.02
    t = dt * np.arange(1, int(6.0 / dt) + 1)
    w = 2 * np.pi * f

    def tri(theta):   # band-limited triangle with the phase of sin, harmonics 1, 3, 5
        h = np.array([1, 3, 5])
        return 8 / np.pi ** 2 * np.sum(((-1) ** ((h - 1) // 2)) * np.sin(
            np.multiply.outer(theta, h)) / h ** 2, axis=-1)

    def first_order(theta):
        h = np.array([1, 3, 5])
        gain = 1 / np.sqrt(1 + (h * w * big_t) ** 2)
        return 8 / np.pi ** 2 * np.sum(((-1) ** ((h - 1) // 2)) * gain * np.sin(
            np.multiply.outer(theta, h) - np.arctan(h * w * big_t)) / h ** 2, axis=-1)

    ref = 3.0 * tri(w * t)
    lm = {"MN": np.column_stack([1e-3 * tri(w * (t - tau)), -2e-3 * tri(w * (t - tau))]),
          "TT": np.column_stack([5e-4 * first_order(w * t), 0.01 + 0 * t]),
          "TB": np.zeros((t.size, 2)), "TD": np.zeros((t.size, 2))}
    res = dynamics.analyse({"t": t, "reference": ref, "landmarks": lm}, f, _cfg(),
                           {"MN_X": 1.0, "MN_Y": -1.0})
    c = res["coordinates"]
    expected = np.degrees(np.angle(np.exp(1j * w * tau)))
    assert c["MN_X"]["lag_deg"] == pytest.approx(expected, abs=1e-6)
    assert c["MN_Y"]["lag_deg"] == pytest.approx(expected, abs=1e-6)
    assert c["TT_X"]["lag_deg"] == pytest.approx(np.degrees(np.arctan(w * big_t)), abs=1e-6)
    assert c["MN_X"]["gain_m_per_sd"] == pytest.approx(1e-3 / 3.0, rel=1e-6)
    assert c["TT_X"]["amplitude_m"] == pytest.approx(
        5e-4 * 8 / np.pi ** 2 / np.sqrt(1 + (w * big_t) ** 2), rel=1e-6)
    assert not c["TT_Y"]["moved"] and c["MN_X"]["moved"]


def _tri(theta):
    """Band-limited triangle (harmonics 1, 3, 5) with the phase of sin."""
    h = np.array([1, 3, 5])
    return 8 / np.pi ** 2 * np.sum(((-1) ** ((h - 1) // 2)) * np.sin(
        np.multiply.outer(theta, h)) / h ** 2, axis=-1)


def _delayed_trials(command, amp, kappa, delays_s, gains, effects):
    """Analysed trials at 1, 3, 5 Hz whose coordinate ``MN_X``, ``MN_Y``, ... is the
    triangle command delayed by ``delays_s[key]`` (s) times ``gains[key]`` (m/SD; negative:
    the response goes against the command), with static effects ``effects`` (m)."""
    out = []
    for f in FREQ:
        dt, w = 0.005, 2 * np.pi * f
        t = dt * np.arange(1, int(6.0 / dt) + 1)
        ref = amp * _tri(w * t)
        lm = {n: np.zeros((t.size, 2)) for n in ("MN", "TT", "TB", "TD")}
        for key, tau in delays_s.items():
            n, axis = key.split("_")
            lm[n][:, "XY".index(axis)] = gains[key] * amp * _tri(w * (t - tau))
        res = dynamics.analyse({"t": t, "reference": ref, "landmarks": lm}, f, _cfg(),
                               effects)
        out.append({"trial": {"command": command, "frequency_hz": f, "amplitude_sd": amp,
                              "cocontraction": kappa,
                              "name": dynamics.trial_name(command, f, amp, kappa)},
                    "analysis": res})
    return out


def test_unwrap_over_frequency_recovers_a_pure_delay_beyond_180_deg():
    """A pure delay tau lags by 360 f tau (deg) at every f: 0.12 s gives 43.2, 129.6 and
    216 deg at 1, 3, 5 Hz, the last measured wrapped as -144 deg."""
    tau = 0.12
    expected = 360.0 * np.array(FREQ) * tau
    wrapped = np.degrees(np.angle(np.exp(1j * np.radians(expected))))
    assert wrapped[2] == pytest.approx(-144.0)
    un = dynamics.unwrap_over_frequency(list(FREQ)[::-1], wrapped[::-1])
    np.testing.assert_allclose(un[::-1], expected, atol=1e-9)
    # from the analysis of the signals themselves, averaged over two series
    res = (_delayed_trials("tongue_tip", 2.0, 0.0, {"TD_Y": tau}, {"TD_Y": 1e-3},
                           {"TD_Y": 1e-3})
           + _delayed_trials("tongue_tip", 3.0, 0.0, {"TD_Y": 0.11}, {"TD_Y": 1e-3},
                             {"TD_Y": 1e-3}))
    assert dynamics.unwrap_results(res, {**_cfg(), "min_amplitude_m": 1e-4}) == []
    table = dynamics.summary_table(res)
    for f in FREQ:   # the mean of 360 f 0.12 and 360 f 0.11, not of their wrapped values
        assert table["tongue_tip"][f"{f:g}"]["TD_Y"][0] == pytest.approx(
            360.0 * f * 0.115, abs=1e-3)


def test_a_reversed_or_noise_level_coordinate_is_left_out_of_the_comparisons():
    """tongue_body: TT and TD X lag their Y (X delay 10 ms, Y 20 ms: the check holds);
    TB_X goes against its static effect (gain -1 mm/SD with a positive effect: its 1 Hz lag
    is 3.6 - 180 deg) and TD_Y's static effect (50 um) is below the 100 um noise: both are
    left out, with their gains, and the check is judged on the TT pairs alone."""
    delays = {"TT_X": 0.01, "TT_Y": 0.02, "TB_X": 0.01, "TB_Y": 0.02, "TD_X": 0.01,
              "TD_Y": 0.02}
    gains = {k: 1e-3 for k in delays}
    gains["TB_X"] = -1e-3
    effects = {k: 2e-3 for k in delays}
    effects["TD_Y"] = 5e-5
    res = _delayed_trials("tongue_body", 2.0, 0.0, delays, gains, effects)
    ex = dynamics.unwrap_results(res, {**_cfg(), "min_amplitude_m": 1e-4})
    got = {e["coordinate"]: e for e in ex}
    assert set(got) == {"TB_X", "TD_Y"}
    assert got["TB_X"]["reason"] == "reversed" and got["TD_Y"]["reason"] == "no static effect"
    assert got["TB_X"]["gain_m_per_sd"]["1"] == pytest.approx(1e-3, rel=1e-6)
    assert got["TB_X"]["lag_deg"]["1"] == pytest.approx(3.6 - 180.0, abs=1e-6)
    rows = dynamics.checks(res, dynamics.summary_table(res), {})
    assert rows[0]["passed"] is True and rows[0]["score"] == "3/3"
    for f in FREQ:   # TT's pair is judged at the lags of its delays
        assert dynamics.summary_table(res)["tongue_body"][f"{f:g}"]["TT_Y"][0] == \
            pytest.approx(360.0 * f * 0.02, abs=1e-6)


def _fake_result(command, f, a, k, lags):
    return {"trial": {"command": command, "frequency_hz": f, "amplitude_sd": a,
                      "cocontraction": k, "name": dynamics.trial_name(command, f, a, k)},
            "analysis": {"coordinates": {key: {"lag_deg": v, "amplitude_m": 1e-3,
                                               "gain_m_per_sd": 5e-4, "moved": True}
                                         for key, v in lags.items()}}}


def test_checks_pass_and_fail_as_their_definition_says():
    good = [_fake_result("jaw_rotation", 3.0, 2.0, k, {"MN_Y": 50 - 10 * k, "TT_Y": 20 - 10 * k,
                                                        "TB_Y": 25, "TD_Y": 30})
            for k in (0.0, 0.25)]
    good += [_fake_result("tongue_body", 3.0, 2.0, 0.0, {"TT_X": 10, "TT_Y": 20, "TB_X": 10,
                                                          "TB_Y": 20, "TD_X": 5, "TD_Y": 9})]
    rows = dynamics.checks(good, dynamics.summary_table(good), {})
    assert [r["passed"] for r in rows] == [True, True, True]
    assert [r["score"] for r in rows] == ["1/1 frequencies", "3/3", "2/2"]
    bad = [_fake_result("jaw_rotation", 3.0, 2.0, k, {"MN_Y": 10 + 10 * k, "TT_Y": 20,
                                                       "TB_Y": 25, "TD_Y": 30})
           for k in (0.0, 0.25)]
    rows = dynamics.checks(bad, dynamics.summary_table(bad), {})
    assert rows[0]["passed"] is False and rows[-1]["passed"] is False
    assert rows[0]["score"] == "0/1 frequencies" and rows[-1]["score"] == "0/2"


def test_bag_comparison_of_identical_results_passes_and_of_shifted_fails():
    res = [_fake_result("tongue_tip", 5.0, 3.0, 0.25, {"TT_Y": 30.0, "TT_X": 12.0})]
    cfg = {"bag_tolerance_deg": 3.0, "bag_tolerance_amplitude": 0.05}
    cmp = dynamics.compare_bag(res, res, cfg)
    assert cmp["passed"] and cmp["max_lag_difference_deg"] == 0.0 and cmp["coordinates"] == 2
    shifted = [_fake_result("tongue_tip", 5.0, 3.0, 0.25, {"TT_Y": 34.0, "TT_X": 12.0})]
    cmp = dynamics.compare_bag(res, shifted, cfg)
    assert not cmp["passed"] and cmp["max_lag_difference_deg"] == pytest.approx(4.0)


def test_trial_list_names_existing_trajectory_files():
    from vocaltract.control.trajectory import resolve_trajectory
    trials = dynamics.trial_list(load_config()["dynamics"])
    assert len(trials) == 6 * 3 * 2 * 2
    assert len({t["name"] for t in trials}) == len(trials)
    for t in trials:
        assert resolve_trajectory(t["trajectory"]).exists()


def test_relative_to_jaw_keeps_a_jaw_fixed_point_fixed():
    from vocaltract.analysis.experiments.common import jaw_frame
    from vocaltract.physics.model import BONE_DOFS, Model
    from vocaltract.physics.kinematics import jaw_point
    model = Model.from_config()
    q0 = model.rest_configuration()
    q1 = q0.copy()
    j = model.kernel.ij
    q1[j + BONE_DOFS.index("jaw_x0")] += 0.003
    q1[j + BONE_DOFS.index("jaw_rotation")] -= 0.12
    r = np.array([0.04, -0.01])
    p0, p1 = jaw_point(model.kernel, q0, r), jaw_point(model.kernel, q1, r)
    assert np.linalg.norm(p1 - p0) > 1e-3
    back = relative_to_jaw(p1, jaw_frame(model, q1), jaw_frame(model, q0))
    np.testing.assert_allclose(back, p0, atol=1e-12)


# ----------------------------------------------------------------------------- CLI, --quick

@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    from vocaltract.physics.model import Model
    tmp = tmp_path_factory.mktemp("experiments")
    basis = development_basis(Model.from_config(), tmp / "basis.yaml")
    out = tmp / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "vocaltract.cli", "experiments", "commands", "--quick",
         "--out", str(out), "--basis", str(basis), "--json", "--no-progress"],
        capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, proc


def test_quick_cli_prints_one_json_object_and_writes_the_report(quick_run):
    out, proc = quick_run
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1
    summary = json.loads(lines[0])
    assert summary["experiments"]["commands"]["status"] == "done"
    assert (out / "fig5_commands.png").stat().st_size > 10_000
    doc = json.loads((out / "results.json").read_text())
    assert doc["meta"]["quick"] is True
    assert "Fig. 5" in (out / "report.md").read_text()


def test_a_command_at_plus_amplitude_moves_opposite_to_minus(quick_run):
    """Smooth statics: to first order the +A and -A displacements are opposite (cosine
    -1); at 4 SD of 1 mm the model is close to linear, so each command's main point moves
    the other way at -A than at +A."""
    out, _ = quick_run
    per = json.loads((out / "results.json").read_text())["experiments"]["commands"][
        "results"]["per_command"]
    main = {"jaw_rotation": "MN", "jaw_protrusion": "MN", "larynx_height": "larynx",
            "tongue_dorsum": "TD", "tongue_tip": "TT", "tongue_body": "TB"}
    for command, point in main.items():
        assert per[command]["opposition_cosine"][point] < -0.9, command
        d = per[command]["displacement_m"][point]
        assert np.hypot(*d["plus"]) > 1e-5


def test_zero_order_hold_of_the_reference_is_accounted_for():
    """A reference sample at t_k is the input held over (t_k - h, t_k] (here the command
    sampled at the chunk's start, c(t_k - h)); that staircase's fundamental is c's delayed
    by h / 2. A response lagging the staircase input by phi must be measured at phi, though
    the samples themselves lag c by a whole h."""
    f, h, phi = 5.0, 0.005, np.radians(37.0)
    w = 2 * np.pi * f
    t = h * np.arange(1, 1201)
    ref = np.sin(w * (t - h))
    x = 1e-3 * np.sin(w * (t - h / 2) - phi)
    lm = {n: np.column_stack([x, x]) for n in ("MN", "TT", "TB", "TD")}
    cfg = {**_cfg(), "n_harmonics": 1, "trend": False}
    res = dynamics.analyse({"t": t, "reference": ref, "landmarks": lm, "hold_s": h}, f, cfg,
                           {})
    assert res["coordinates"]["TT_Y"]["lag_deg"] == pytest.approx(37.0, abs=1e-9)


@pytest.fixture(scope="module")
def model_and_basis(tmp_path_factory):
    from vocaltract.control.commands import load_basis
    from vocaltract.physics.model import Model
    model = Model.from_config()
    path = development_basis(model, tmp_path_factory.mktemp("basis") / "basis.yaml")
    return model, load_basis(path)


def test_costs_of_a_basis_against_itself_are_zero_and_against_a_rotated_one_are_not(
        model_and_basis, tmp_path):
    from vocaltract.analysis.experiments import costs
    from vocaltract.analysis.experiments.common import Context
    model, basis = model_and_basis
    cfg = load_config(quick=True)
    ctx = Context(model=model, basis=basis, config=cfg, out=tmp_path, progress=False,
                  extra={"basis_force": basis})
    res = costs.run(ctx)
    assert max(res["results"]["lambda_angle_deg"].values()) < 1e-5
    assert max(v for c in res["results"]["motion_angle_deg"].values()
               for v in c.values()) < 1e-5
    # the tongue tip direction rotated by 30 deg towards the dorsum direction (in their
    # plane): exactly 30 deg in lambda space, the others unchanged
    d = basis.directions.copy()
    i, j = COMMANDS.index("tongue_tip"), COMMANDS.index("tongue_dorsum")
    d[i] = np.cos(np.radians(30)) * d[i] + np.sin(np.radians(30)) * d[j]
    other = CommandBasis(basis.fibre_names, basis.mean, d, basis.sd,
                         basis.full_cocontraction_m)
    angles = costs.lambda_angles(basis, other)
    assert angles["tongue_tip"] == pytest.approx(30.0, abs=1e-9)
    assert angles["tongue_body"] == pytest.approx(0.0, abs=1e-6)
    assert (tmp_path / "costs_angles.png").exists()


def test_fibres_run_on_a_synthetic_corpus(model_and_basis, tmp_path):
    """Per muscle, fibre lambdas driven by k independent sources of equal variance along
    orthogonal fibre patterns need exactly ceil(0.75 k) components."""
    from vocaltract.analysis.experiments.common import Context
    model, basis = model_and_basis
    rng = np.random.default_rng(5)
    frames = 400
    lam = np.tile(model.rest_lengths(), (frames, 1))
    muscles = np.array(model.fibre_muscles)
    sources = {"GG": 1, "SL": 2, "VE": 3}
    for m, k in sources.items():
        idx = np.flatnonzero(muscles == m)
        pattern, _ = np.linalg.qr(rng.standard_normal((idx.size, k)))
        s = rng.standard_normal((frames, k))
        s = np.linalg.qr(s - s.mean(0))[0] * np.sqrt(frames)   # exactly uncorrelated, unit
        lam[:, idx] += 1e-3 * s @ pattern.T
    cfg = load_config(quick=True)
    cfg["fibres"]["published_components"] = {m: 1 for m in sources}
    cfg["fibres"]["max_frames"] = None
    ctx = Context(model=model, basis=basis, config=cfg, out=tmp_path, progress=False,
                  extra={"corpus_lambdas": lam})
    res = fibres.run(ctx)
    per = res["results"]["per_muscle"]
    assert {m: per[m]["components"] for m in sources} == {"GG": 1, "SL": 2, "VE": 3}
    assert per["VE"]["cumulative_variance"][0] == pytest.approx(1 / 3, abs=1e-9)
    assert [r["ours"] for r in res["comparisons"]] == [1, 2, 3]
    assert (tmp_path / "fig6_fibres.png").exists()


def test_fibres_cli_reads_a_fits_file_and_uses_only_successful_frames(quick_run, tmp_path):
    """A fits file (the layout of vocaltract.inversion.fit_corpus) whose successful frames vary
    along one pattern per muscle and whose failed frames are noise: one component everywhere."""
    from vocaltract.inversion.fit_corpus import FitsTable
    from vocaltract.physics.model import BONE_DOFS, Model
    model = Model.from_config()
    rng = np.random.default_rng(11)
    n = 80
    lam = np.tile(model.rest_lengths(), (n, 1)) + 1e-3 * np.outer(
        rng.standard_normal(n), rng.standard_normal(len(model.fibre_names)))
    success = np.ones(n, bool)
    success[::4] = False
    lam[~success] += 1e-2 * rng.standard_normal((int((~success).sum()), lam.shape[1]))
    arrays = {"done": np.ones(n, bool), "success": success, "lam": lam,
              "q": np.zeros((n, model.ndof)), "fibre_names": np.array(model.fibre_names),
              "bone_dofs": np.array(BONE_DOFS), "bone_index": np.array(model.kernel.ij)}
    fits = FitsTable(arrays, {"cost": "cocontraction", "note": "synthetic, test"}).save(
        tmp_path / "fits.npz")
    out_dir, _ = quick_run
    proc = subprocess.run(
        [sys.executable, "-m", "vocaltract.cli", "experiments", "fibres", "--quick",
         "--out", str(tmp_path / "out"), "--basis", str(out_dir.parent / "basis.yaml"),
         "--corpus", str(fits), "--json", "--no-progress"],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout)["experiments"]["fibres"]
    assert res["status"] == "done"
    assert all(r["ours"] == 1 for r in res["comparisons"])


def test_damping_sweep_marks_stability_and_a_larger_viscosity_adds_lag(tmp_path):
    """``experiments dynamics --damping-sweep`` on one 5 Hz jaw rotation trial (the data
    basis): without fibre viscosity the neutral posture self-excites, with the configured
    one it does not; a viscous damper in parallel with the jaw muscles delays the jaw below
    its resonance, so MN's vertical lag grows from the configured value to 50 ms."""
    from vocaltract.control.commands import load_basis
    from vocaltract.analysis.experiments.common import Context
    from vocaltract.physics.model import Model
    model = Model.from_config()
    chosen = float(model.params["muscle"]["viscosity_time_s"])
    cfg = load_config(quick=True)
    cfg["dynamics"].update(frequencies_hz=[5.0], amplitudes_sd=[2.0], cocontractions=[0.0],
                           damping_sweep={"viscosity_time_s": [0.0, chosen, 0.05],
                                          "commands": ["jaw_rotation"],
                                          "stability_postures": ["neutral"]})
    ctx = Context(model=model, basis=load_basis().in_order(model.fibre_names), config=cfg,
                  out=tmp_path, progress=False, extra={"damping_sweep": True})
    out = dynamics.run(ctx)
    assert (tmp_path / "lags_vs_damping.png").stat().st_size > 10_000
    res = out["results"]
    assert res["stable"] == {"0": False, f"{chosen:g}": True, "0.05": True}
    assert res["smallest_stable_viscosity_time_s"] == chosen
    lag = {k: t["jaw_rotation"]["5"]["MN_Y"][0] for k, t in res["lags_averaged_deg"].items()}
    assert lag["0.05"] > lag[f"{chosen:g}"]
    assert len(out["comparisons"]) == 2


def test_sec2d_trials_on_two_workers_match_one_process(tmp_path):
    """The trial sweep as Dask tasks (2 local workers) gives the lags of the same trials run
    in this process: each worker rebuilds the model from the parameters it is sent (the
    development basis: the property is the distribution's, not the data's)."""
    from vocaltract.control.commands import load_basis
    from vocaltract.analysis.experiments.common import Context
    from vocaltract.physics.model import Model
    model = Model.from_config()
    cfg = load_config(quick=True)["dynamics"]
    cfg.update(frequencies_hz=[3.0], amplitudes_sd=[2.0], cocontractions=[0.0],
               commands=["jaw_rotation", "tongue_tip"])
    trials = dynamics.trial_list(cfg)
    basis = load_basis(development_basis(model, tmp_path / "basis.yaml"))
    runs = {}
    for jobs in (1, 2):
        ctx = Context(model=model, basis=basis, config={"dynamics": cfg}, out=tmp_path,
                      progress=False, jobs=jobs)
        runs[jobs] = dynamics.in_core_trials(model, basis, trials, cfg, ctx)
    assert len(runs[1]["results"]) == len(trials) and runs[1]["failed"] == []
    # Equal to the Newton tolerance, not bitwise: a model keeps its Newton matrix (and the
    # contraction rate of its stopping rule) from one trial to the next, and here the second
    # trial runs on another worker's fresh model (which worker runs which trial varies).
    # Amplitudes: relative 1e-5, or the Newton position tolerance for a coordinate the
    # command hardly moves (measured: 1.6 nm on a 69 um amplitude, 1.2e-10 m on a 9.5 um
    # TD_Y_rel). Lags: 1e-3 degrees, or the phase that a position error of the Newton
    # tolerance moves a sinusoid of that amplitude by, tol / amplitude rad (0.004 degrees
    # measured on the 9.5 um TD_Y_rel with Broyden's second update, within its 0.06).
    newton_tol = model.params["integrator"]["newton_tol_position_m"]
    for a, b in zip(runs[1]["results"], runs[2]["results"]):
        assert a["trial"] == b["trial"]
        for coord, x in a["analysis"]["coordinates"].items():
            y = b["analysis"]["coordinates"][coord]
            phase = np.degrees(newton_tol / x["amplitude_m"])
            assert y["lag_deg"] == pytest.approx(x["lag_deg"], abs=max(1e-3, phase)), coord
            assert y["amplitude_m"] == pytest.approx(x["amplitude_m"], rel=1e-5,
                                                     abs=newton_tol), coord


def test_lag_split_filter_part_is_the_critically_damped_filters_lag(model_and_basis):
    """The force development filter F = M / (1 + tau s)^2 is linear in every fibre, so the
    filtered torque's fundamental lags the drive's by exactly 2 atan(omega tau), whatever
    the rest of the loop does (50.5 deg at 5 Hz for tau = 15 ms); and the parts add up to
    the jaw angle's lag."""
    from vocaltract.analysis.experiments import lagsplit
    model, basis = model_and_basis
    cfg = load_config(quick=True)["dynamics"]
    split = lagsplit.run_split(model, basis, cfg, {"command": "jaw_rotation",
                                                   "amplitude_sd": 2.0,
                                                   "cocontractions": [0.0]})
    tau = model.params["muscle"]["force_filter_tau_s"]
    level = split["levels"]["0"]
    for f in cfg["frequencies_hz"]:
        fk = f"{f:g}"
        assert level["parts_deg"]["filter"][fk] == pytest.approx(
            np.degrees(2 * np.arctan(2 * np.pi * f * tau)), abs=0.5)
        assert sum(p[fk] for p in level["parts_deg"].values()) == pytest.approx(
            level["lags_deg"]["jaw_angle"][fk], abs=1e-9)


def test_bootstrap_resample_keeps_whole_sentences_with_their_repeats():
    from vocaltract.analysis.experiments.bootstrap import resample_frames
    sentence = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2])
    idx = resample_frames(sentence, np.array([2, 0, 2]))
    np.testing.assert_array_equal(idx, [5, 6, 7, 8, 0, 1, 2, 5, 6, 7, 8])
