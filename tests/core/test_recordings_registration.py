"""Head frame and registration of ``vocaltract.io.recordings``: head correction recovers a
known rigid motion, the occlusal-plane frame a known one, the similarity fit a known
transform of PB's palate and incisor (exactly without noise, within a derived tolerance with
noise), and ``vocaltract import xrmb`` end to end."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from vocaltract.io.recordings.head import HeadFrame, head_correct, reference_pose
from vocaltract.io.recordings.recording import Recording
from vocaltract.io.recordings.registration import Similarity, fit_similarity, model_palate
from vocaltract.io.recordings.xrmb import PELLETS

VOCALTRACT = Path(sys.executable).parent / "vocaltract"
TRUE = Similarity(rotation_rad=0.25, translation_m=np.array([0.012, -0.007]), scale=1.12)
"""A head frame of another speaker: tilted 14 degrees, shifted, 12 % larger than PB."""


def _on_palate(k, start=0.15):
    """k points of PB's palate polyline, equally spaced in arc length from the fraction
    ``start`` of its length to the incisor (on the polyline, corners included)."""
    curve, _ = model_palate()
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])
    at = np.linspace(start * s[-1], s[-1], k)
    return np.column_stack([np.interp(at, s, curve[:, c]) for c in range(2)])


def _speaker_palate(k=60, noise_m=0.0, seed=5):
    """(trace (k, 2), upper incisor (2,)) in the head frame of TRUE: PB's palate from 15 %
    of its length to the incisor, sampled along the arc, mapped back through TRUE, noised."""
    _, incisor = model_palate()
    trace = TRUE.invert(_on_palate(k))
    ui = TRUE.invert(incisor)
    rng = np.random.default_rng(seed)
    return trace + rng.normal(0, noise_m, trace.shape), ui + rng.normal(0, noise_m, 2)


def test_head_correction_recovers_a_known_rigid_motion():
    rng = np.random.default_rng(1)
    n = 50
    refs_head = np.array([[0.09, 0.02, 0.0], [0.0, -0.01, 0.06], [0.0, -0.01, -0.06]])
    tongue_head = rng.uniform(-0.03, 0.03, (n, 3))             # moves in the head frame
    rot = Rotation.from_rotvec(rng.normal(0, 0.15, (n, 3)))    # the head moves
    shift = rng.normal(0, 0.01, (n, 3))
    sensors = {f"R{i}": rot.apply(np.tile(p, (n, 1))) + shift
               for i, p in enumerate(refs_head)}
    sensors["TT"] = rot.apply(tongue_head) + shift
    sensors["R1"][7] = np.nan                                   # a reference lost
    rec = Recording(times=np.arange(n) / 100, sensors=sensors, source="mem", rate_hz=100,
                    format="tsv")
    refs = ("R0", "R1", "R2")
    pose = reference_pose(rec, refs, 0)
    corrected, report = head_correct(rec, refs, pose)
    # the truth in the frame of sample 0: x0 = R0 x + t0
    want = rot[0].apply(tongue_head) + shift[0]
    ok = np.arange(n) != 7
    np.testing.assert_allclose(corrected.sensors["TT"][ok], want[ok], atol=1e-12)
    assert np.isnan(corrected.sensors["TT"][7]).all()
    assert report["uncorrectable_samples"] == 1 and report["fit_rms_m"]["max"] < 1e-12


def test_occlusal_plane_frame_from_front_back_left():
    # a head frame rotated and shifted in the recording: recover x anterior, y superior
    rot = Rotation.from_euler("zyx", [30, -20, 10], degrees=True)
    o = np.array([0.01, 0.02, -0.03])

    def rec(p):                         # head frame (x ant, y sup, z right) -> recording
        return rot.apply(p) + o

    frame = HeadFrame.from_plane_points(rec([0, 0, 0]), rec([-0.05, 0, 0]),
                                        rec([-0.04, 0, -0.03]), "test")
    pts = np.array([[0.01, 0.02, 0.0], [-0.03, -0.01, 0.004]])
    np.testing.assert_allclose(frame.project(rec(pts)), pts[:, :2], atol=1e-14)
    np.testing.assert_allclose(frame.out_of_plane(rec(pts)), pts[:, 2], atol=1e-14)
    axes = HeadFrame.from_axes(["-y", "z"], 3, "m.yaml")
    np.testing.assert_array_equal(axes.project([[1.0, 2.0, 3.0]]), [[-2.0, 3.0]])


def test_registration_recovers_a_known_similarity_exactly_without_noise():
    trace, ui = _speaker_palate()
    sim, res = fit_similarity(trace, ui)
    assert sim.rotation_rad == pytest.approx(TRUE.rotation_rad, abs=1e-7)
    assert sim.scale == pytest.approx(TRUE.scale, rel=1e-7)
    np.testing.assert_allclose(sim.translation_m, TRUE.translation_m, atol=1e-8)
    assert res["palate_max_m"] < 1e-8 and res["incisor_m"] < 1e-8


def _predicted_error_sd(trace, ui, sigma):
    """Standard deviation of the fitted map's error at each clean point (K + 1,) [m], to
    first order: with residual Jacobian J (K trace distances: the curve normal n_k dotted
    with d m_k / dv; the incisor rows w d m_u / dv) and residual noise E (s sigma on a
    distance, w s sigma on an incisor coordinate, sigma per head-frame coordinate), the
    parameters' covariance is C = (J'J)^-1 J' E E' J (J'J)^-1 and a point's error
    covariance G C G' with G = d m / dv."""
    curve, _ = model_palate()
    v0 = np.array([TRUE.rotation_rad, *TRUE.translation_m, np.log(TRUE.scale)])
    pts = np.vstack([trace, ui])
    h = 1e-7
    g = np.stack([(Similarity.from_vector(v0 + h * e).apply(pts)
                   - Similarity.from_vector(v0 - h * e).apply(pts)) / (2 * h)
                  for e in np.eye(4)], axis=-1)                           # (K + 1, 2, 4)
    m = TRUE.apply(trace)
    a, d = curve[:-1], np.diff(curve, axis=0)
    t = np.clip(((m[:, None] - a) * d).sum(-1) / (d * d).sum(-1), 0, 1)
    seg = np.linalg.norm(m[:, None] - (a + t[..., None] * d), axis=-1).argmin(axis=1)
    normal = d[seg] @ np.array([[0.0, 1.0], [-1.0, 0.0]]) / np.linalg.norm(d[seg],
                                                                          axis=1)[:, None]
    w = np.sqrt(len(trace))
    jac = np.vstack([np.einsum("kc,kcp->kp", normal, g[:-1]), w * g[-1]])
    noise = TRUE.scale * sigma * np.concatenate([np.ones(len(trace)), [w, w]])
    pinv = np.linalg.solve(jac.T @ jac, jac.T)
    cov = pinv @ np.diag(noise ** 2) @ pinv.T
    return np.sqrt(np.einsum("kcp,pq,kcq->k", g, cov, g))


def test_registration_with_noise_within_the_derived_tolerance():
    """Noise sigma per coordinate on the K trace points and the incisor: the recovered map
    is within 4 predicted standard deviations (:func:`_predicted_error_sd`) of the true one
    at every point, and the palate residual, the noise's normal component, has an RMS of
    sigma (times the scale) to within 3 standard errors, 3 / sqrt(2 (K - 4))."""
    sigma, k = 3e-4, 60
    clean, clean_ui = _speaker_palate(k)
    bound = 4 * _predicted_error_sd(clean, clean_ui, sigma)
    for seed in range(3):
        trace, ui = _speaker_palate(k, sigma, seed)
        sim, res = fit_similarity(trace, ui)
        error = np.linalg.norm(sim.apply(np.vstack([clean, clean_ui]))
                               - TRUE.apply(np.vstack([clean, clean_ui])), axis=1)
        assert np.all(error < bound), (seed, error.max(), bound.max())
        rms = res["palate_rms_m"] / (TRUE.scale * sigma)
        assert abs(rms - 1) < 3 / np.sqrt(2 * (k - 4)), (seed, res)
    assert bound.max() < 2e-3                 # and the registration is worth having


# --------------------------------------------------------------------------- the CLI

def _write_xrmb(path, times_s, pellets_m):
    """A .txy file: ms, then x y of the 8 pellets in um, 1000000 for NaN."""
    lines = []
    for k, t in enumerate(times_s):
        cells = [f"{t * 1e3:.4f}"]
        for p in PELLETS:
            xy = pellets_m[p][k]
            cells += (["1000000", "1000000"] if np.isnan(xy).any()
                      else [f"{v * 1e6:.4f}" for v in xy])
        lines.append(" ".join(cells))
    path.write_text("\n".join(lines) + "\n")


def _vocaltract(*args, cwd):
    run = subprocess.run([str(VOCALTRACT), *map(str, args)], cwd=cwd, capture_output=True,
                         text=True, timeout=300)
    return run


def test_import_xrmb_end_to_end_frames_map_back_to_the_originals(tmp_path):
    rng = np.random.default_rng(3)
    n = 30
    t = 0.1 + np.arange(n) / 145.6
    _, incisor = model_palate()
    # pellets in the model frame (below PB's palate), then put in the speaker's head frame
    model_pts = {p: rng.uniform([-0.03, -0.01], [0.04, 0.015], (n, 2)) for p in PELLETS}
    model_pts["MNI"] = incisor + rng.normal(0, 0.002, (n, 2)) - [0, 0.01]
    head = {p: TRUE.invert(v) for p, v in model_pts.items()}
    head["T2"][4] = np.nan                              # a lost pellet
    for p in ("T1", "T2", "T3", "T4"):
        head[p][9] = np.nan                             # no tongue point: frame skipped
    # XRMB's frame has the upper incisor at the origin: shift everything so
    ui_head = TRUE.invert(incisor)
    head = {p: v - ui_head for p, v in head.items()}
    txy = tmp_path / "tp001.txy"
    _write_xrmb(txy, t, head)
    trace = TRUE.invert(_on_palate(50))
    pal = tmp_path / "JW11_pal.dat"
    np.savetxt(pal, (trace - ui_head) * 1e6, fmt="%.4f")
    out = tmp_path / "imported"
    run = _vocaltract("import", "xrmb", txy, "--palate", pal, "--out", out, "--json",
                      cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["frames"] == n - 1 and summary["skipped_frames"] == 1
    assert summary["missing"][str(txy)]["T2"]["missing"] == 2
    assert summary["residuals"]["palate_max_m"] < 1e-6
    seq = json.loads((out / "sequence.json").read_text())
    assert seq["format"] == "xrmb" and seq["rate_hz"] == pytest.approx(145.6, rel=1e-4)
    assert seq["points"]["T1"] == "tongue" and seq["points"]["UL"] == "lip"
    assert [f["time_s"] for f in seq["frames"]] == pytest.approx(list(np.delete(t, 9)))
    reg = yaml.safe_load((out / "registration.yaml").read_text())
    assert reg["transform"]["scale"] == pytest.approx(TRUE.scale, rel=1e-6)
    assert reg["transform"]["rotation_rad"] == pytest.approx(TRUE.rotation_rad, abs=1e-6)
    for entry, k in zip(seq["frames"], np.delete(np.arange(n), 9)):
        frame = json.loads((out / entry["file"]).read_text())
        assert frame["time_s"] == pytest.approx(t[k])
        want = {p for p in ("T1", "T2", "T3", "T4") if not (p == "T2" and k == 4)}
        assert set(frame["points"]) == want
        for p in want:
            np.testing.assert_allclose(frame["points"][p], model_pts[p][k], atol=1e-6)
        np.testing.assert_allclose(frame["incisor"], model_pts["MNI"][k], atol=1e-6)
        assert frame["larynx_height"] is None
        np.testing.assert_allclose(frame["other"]["UL"], model_pts["UL"][k], atol=1e-6)
    # the registration reused, and the lost pellet interpolated, give the same frames
    again = tmp_path / "again"
    run = _vocaltract("import", "xrmb", txy, "--registration", out / "registration.yaml",
                      "--missing", "interpolate", "--out", again, "--json", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    first = json.loads((again / "frames" / "000004.json").read_text())
    np.testing.assert_allclose(first["points"]["T2"], model_pts["T2"][[3, 5]].mean(axis=0),
                               atol=1e-6)                 # midpoint of its neighbours
    same = json.loads((again / "frames" / "000000.json").read_text())
    np.testing.assert_allclose(same["points"]["T1"], model_pts["T1"][0], atol=1e-6)


def test_import_errors_are_one_line(tmp_path):
    txy = tmp_path / "bad.txy"
    txy.write_text("10 1 2 3\n")
    run = _vocaltract("import", "xrmb", txy, "--palate", txy, "--out", tmp_path / "o",
                      cwd=tmp_path)
    assert run.returncode != 0
    err = run.stderr.strip()
    assert "\n" not in err and "bad.txy: sample 0: field LL y" in err, err
    run = _vocaltract("import", "tsv", txy, "--palate", txy, "--out", tmp_path / "o",
                      cwd=tmp_path)
    assert run.returncode != 0 and "--map" in run.stderr


def test_import_tsv_removes_head_movement_before_registering(tmp_path):
    """3-D EMA: the head moves (rigidly, references R0-R2, upper incisor UI on the skull);
    after correction to sample 0 (where the head frame is the recording's) and registration,
    the tongue points are the model-frame truth."""
    rng = np.random.default_rng(8)
    n = 12
    _, incisor = model_palate()
    ui = TRUE.invert(incisor)
    skull = {"R0": [0.08, 0.03, 0.0], "R1": [-0.01, 0.0, 0.05], "R2": [-0.01, 0.0, -0.05],
             "UI": [*ui, 0.0]}
    tt_model = rng.uniform([-0.02, -0.005], [0.03, 0.01], (n, 2))
    tt_head = np.column_stack([TRUE.invert(tt_model), np.zeros(n)])
    rot = Rotation.from_rotvec(np.vstack([np.zeros(3), rng.normal(0, 0.1, (n - 1, 3))]))
    shift = np.vstack([np.zeros(3), rng.normal(0, 0.01, (n - 1, 3))])
    pos = {k: rot.apply(np.tile(v, (n, 1))) + shift for k, v in skull.items()}
    pos["TT"] = rot.apply(tt_head) + shift
    names = list(pos)
    lines = ["Time\t" + "\t".join(f"{s} {c}" for s in names for c in "XYZ")]
    for k in range(n):
        lines.append("\t".join([f"{k / 100:.4f}"] + [f"{v * 1e3:.9f}" for s in names
                                                      for v in pos[s][k]]))
    (tmp_path / "t.tsv").write_text("\n".join(lines) + "\n")
    (tmp_path / "m.yaml").write_text(
        "sensors:\n  TT: tongue\n  UI: upper_incisor\n  R0: reference\n  R1: reference\n"
        "  R2: reference\nhead_correction: {references: [R0, R1, R2], sample: 0}\n"
        "head_frame: {axes: [x, y]}\n")
    np.savetxt(tmp_path / "pal.txt", TRUE.invert(_on_palate(40)) * 1e3)
    run = _vocaltract("import", "tsv", "t.tsv", "--map", "m.yaml", "--palate", "pal.txt",
                      "--out", "o", "--json", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["residuals"]["incisor_m"] < 1e-6
    for k in range(n):
        frame = json.loads((tmp_path / "o" / "frames" / f"{k:06d}.json").read_text())
        np.testing.assert_allclose(frame["points"]["TT"], tt_model[k], atol=1e-6)
    reg = yaml.safe_load((tmp_path / "o" / "registration.yaml").read_text())
    assert reg["head_correction"]["references"] == ["R0", "R1", "R2"]
