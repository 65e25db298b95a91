"""A recording in, lambdas and a bag out (issue 27, parts 3-4): a synthetic XRMB session
simulated by the model (known transform, pellets and lambdas) is imported, registered and
fitted back by the commands a user runs; each check is a property the truth predicts."""

import json

import numpy as np
import pytest

from vocaltract.cli import main
from vocaltract.io.recordings.fit_sequence import SequenceError, load_sequence
from vocaltract.io.bag import read_bag
from vocaltract.io.bag.messages import bag_times
from vocaltract.io.recordings import synthetic
from vocaltract.physics.model import Model

FRAMES = 30
NOISE_M = 5e-5


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """The synthetic session, imported and fitted (fit-sequence in this process)."""
    out = tmp_path_factory.mktemp("session")
    truth = synthetic.synth_recording(out, frames=FRAMES, rate_hz=100.0, noise_m=NOISE_M,
                                      seed=4)
    assert main(["import", "xrmb", str(out / "session.txy"), "--palate",
                 str(out / "session_pal.dat"), "--out", str(out / "import")]) == 0
    assert main(["fit-sequence", str(out / "import"), "--jobs", "1", "--chain-frames", "20",
                 "--no-progress"]) == 0
    summary = json.loads((out / "import" / "fit" / "summary.json").read_text())
    return out, truth, summary, np.load(out / "import" / "fit" / "fits.npz")


def test_every_frame_meets_the_criterion(session):
    _, _, summary, fits = session
    assert summary["frames"] == FRAMES
    assert fits["success"].all(), set(fits["status"])
    assert summary["point_distance_m"]["max"] <= 5e-4


def test_pellets_are_found_where_the_simulation_put_them(session):
    """The fitted configuration's material points at the session's coil coordinates lie
    within a few noise standard deviations (plus the registration's error) of the
    noiseless simulated pellets."""
    out, truth, _, fits = session
    model = Model.from_config()
    names = [str(n) for n in fits["point_names"]]
    u = fits["point_arc"][[names.index(n) for n in synthetic.PELLET_U]]
    found = np.array([synthetic.surface_points(model, q, u) for q in fits["q"]])
    err = np.linalg.norm(found - truth["pellets_m"], axis=-1)
    assert np.max(err) <= 6 * NOISE_M + 1e-4
    # the coils are found on the tongue near where they were glued (the cost decides the
    # rest: the points fix the surface only at four places)
    assert np.max(np.abs(u - list(synthetic.PELLET_U.values()))) <= 0.3


def test_registration_recovers_the_head_frame(session):
    out, truth, _, _ = session
    import yaml
    reg = yaml.safe_load((out / "import" / "registration.yaml").read_text())["transform"]
    assert reg["rotation_rad"] == pytest.approx(truth["rotation_rad"], abs=2e-3)
    assert reg["scale"] == pytest.approx(truth["scale"], rel=3e-3)
    assert np.linalg.norm(np.array(reg["translation_m"]) - truth["translation_m"]) <= 2e-4


def test_the_bag_holds_the_fitted_states_and_lambdas(session):
    """The bag (read with rosbags, from its own schemas) has one lambda, articulator_state
    and mesh_state per successful frame at the recording's times, and its states are the
    fitted configurations (landmarks and node positions recomputed from q)."""
    out, truth, _, fits = session
    model = Model.from_config()
    data = read_bag(out / "import" / "fit" / "bag")
    lam, art, mesh = (data[f"/{n}"] for n in ("lambda", "articulator_state", "mesh_state"))
    assert len(lam.t) == len(art.t) == len(mesh.t) == FRAMES
    assert np.allclose(lam.t, truth["time_s"], atol=1e-9)
    assert np.allclose(np.vstack(lam.fields["lambda_m"]), fits["lambda_m"])
    x = np.array([model.node_positions_q(q) for q in fits["q"]])
    assert np.allclose(np.vstack(mesh.fields["x"]), x[..., 0])
    mn = np.array([model.landmarks_q(q)["MN"] for q in fits["q"]])
    assert np.allclose(art.fields["mn.x"], mn[:, 0]) and np.allclose(art.fields["mn.y"], mn[:, 1])


def test_the_observed_bag_is_the_frames(session):
    """The import's observed_bag holds one ObservedFrame per frame file, at its time, with
    its points and incisor (the fitter's live input)."""
    out, _, _, _ = session
    frames = load_sequence(out / "import")
    data = read_bag(out / "import" / "observed_bag")["/observed_frame"]
    assert np.allclose(data.t, [f["time_s"] for f in frames])
    for k, f in enumerate(frames):
        names = list(data.fields["point_names"][k])
        assert sorted(names) == sorted(f["points"])
        for j, n in enumerate(names):
            assert data.fields["point_x"][k][j] == f["points"][n][0]
            assert data.fields["point_y"][k][j] == f["points"][n][1]
        assert data.fields["mn_observed"][k] and data.fields["mn.x"][k] == f["incisor"][0]
    assert len(data.fields["contour_x"][0]) == 0


def test_trials_follow_each_other_in_the_bag():
    t = bag_times(np.array([0.0, 0.01, 0.02, 0.0, 0.01]), np.array([0, 0, 0, 1, 1]))
    assert np.allclose(t, [0.0, 0.01, 0.02, 0.03, 0.04])


def test_not_an_import_folder(tmp_path):
    with pytest.raises(SequenceError, match="not a folder"):
        load_sequence(tmp_path)
    assert main(["fit-sequence", str(tmp_path)]) == 2
