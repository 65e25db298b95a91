"""Commands <-> lambda (paper Sec. II A) and the derived command basis file.

The first tests use a hand-made basis; the last ones load the basis that ``vocaltract
derive-commands`` wrote under ``data/commands/`` (skipped, with the reason, if it is not
there) and check, with static equilibria of the model, that each command moves the
structure it is named for: the jaw commands the incisor MN (rotation: about the condyle,
far behind MN, so mostly vertically; protrusion: along the articular eminence, nearly
horizontal), the larynx command the larynx, the tongue commands TD, TT and TB. These are
properties an anatomical argument predicts, not numbers the derivation computed.
"""

import numpy as np
import pytest
import yaml

from vocaltract.control.commands import (ALL_COMMANDS, COMMANDS, DEFAULT_BASIS_PATHS, CommandBasis,
                                         load_basis)
from vocaltract.errors import ConfigError

M = 36


@pytest.fixture(scope="module")
def basis():
    rng = np.random.default_rng(7)
    directions = rng.normal(size=(len(ALL_COMMANDS), M))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return CommandBasis(tuple(f"F{i}" for i in range(M)), rng.uniform(0.02, 0.08, M),
                        directions, rng.uniform(1e-3, 5e-3, len(COMMANDS)), 0.05,
                        {"tongue": 0.4}, {"source": "test"})


def test_round_trip(basis):
    rng = np.random.default_rng(1)
    amps = rng.normal(size=(5, 3, len(ALL_COMMANDS)))
    lam = basis.to_lambda(amps)
    assert lam.shape == (5, 3, M)
    np.testing.assert_allclose(basis.from_lambda(lam), amps, atol=1e-9)
    # zero amplitudes are the mean; one SD of command k moves lambda by SD_k along v_k
    np.testing.assert_allclose(basis.to_lambda(np.zeros(7)), basis.mean)
    for k in range(len(COMMANDS)):
        a = np.zeros(7)
        a[k] = 1.0
        np.testing.assert_allclose(np.linalg.norm(basis.to_lambda(a) - basis.mean),
                                   basis.sd[k])
    a = np.zeros(7)
    a[-1] = 1.0                 # 100 % cocontraction
    np.testing.assert_allclose(np.linalg.norm(basis.to_lambda(a) - basis.mean), 0.05)
    with pytest.raises(ValueError, match="amplitudes"):
        basis.to_lambda(np.zeros(6))


def test_from_lambda_drops_what_is_outside_the_span(basis):
    rng = np.random.default_rng(2)
    amps = rng.normal(size=len(ALL_COMMANDS))
    q, _ = np.linalg.qr(basis.directions.T, mode="complete")
    outside = q[:, len(ALL_COMMANDS)] * 0.01        # orthogonal to every direction
    np.testing.assert_allclose(basis.from_lambda(basis.to_lambda(amps) + outside), amps,
                               atol=1e-9)


def test_save_load_and_reorder(basis, tmp_path):
    path = basis.save(tmp_path / "b.yaml")
    back = load_basis(path)
    np.testing.assert_allclose(back.directions, basis.directions)
    np.testing.assert_allclose(back.sd, basis.sd)
    assert back.provenance == {"source": "test"}
    names = list(reversed(basis.fibre_names))
    rev = back.in_order(names)
    amps = np.arange(7) / 7.0
    np.testing.assert_allclose(rev.to_lambda(amps), basis.to_lambda(amps)[::-1])
    with pytest.raises(ConfigError, match="do not match"):
        back.in_order(names[:-1] + ["XX"])


@pytest.mark.parametrize("damage, match", [
    (lambda d: d.pop("directions"), "malformed"),
    (lambda d: d["directions"].pop("tongue_tip"), "malformed"),
    (lambda d: d["sd_m"].update(jaw_rotation="big"), "malformed"),
    (lambda d: d["mean_lambda_m"].pop(), "shape"),
    (lambda d: d["directions"]["cocontraction"].__setitem__(0, 5.0), "unit"),
    (lambda d: d["sd_m"].update(larynx_height=-1e-3), "positive"),
    (lambda d: d.update(full_cocontraction_m=float("nan")), "non-finite"),
])
def test_malformed_files_are_refused(basis, tmp_path, damage, match):
    path = basis.save(tmp_path / "b.yaml")
    doc = yaml.safe_load(path.read_text())
    damage(doc)
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=match):
        load_basis(path)


def test_missing_and_non_yaml_files_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="derive-commands"):
        load_basis(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("just a string\n")
    with pytest.raises(ConfigError, match="malformed"):
        load_basis(bad)
    with pytest.raises(ConfigError, match="unknown cost"):
        load_basis(cost="effort")


# ---------------------------------------------------------------------- the real basis
REAL = DEFAULT_BASIS_PATHS["cocontraction"]
needs_basis = pytest.mark.skipif(
    not REAL.exists(), reason=f"{REAL} not derived yet (vocaltract fit-corpus, then "
                              f"vocaltract derive-commands)")
AMP = 4.0


#: Continuation steps from the neutral posture to +-AMP (each equilibrium solved from the
#: previous one, as Fig. 5's postures are).
STEPS = 4


@pytest.fixture(scope="module")
def real():
    """Static equilibria of the real basis at +4 and -4 SD of each command, each reached by
    continuation from the neutral posture: ``effects[name]`` is ``[plus, minus]``, each
    entry None where the forward model finds no equilibrium on that side (the integrator's
    Newton iteration breaks down)."""
    from vocaltract.errors import DivergenceError
    from vocaltract.inversion.factors import static_posture
    from vocaltract.physics.model import Model

    model = Model.from_config()
    b = load_basis(REAL).in_order(model.fibre_names)
    q0, lm0, f0 = static_posture(model, b.mean)
    effects = {}
    for k, name in enumerate(COMMANDS):
        out = []
        for sign in (+1.0, -1.0):
            a = np.zeros(7)
            q = q0
            try:
                for step in range(1, STEPS + 1):
                    a[k] = sign * AMP * step / STEPS
                    q, lm, _ = static_posture(model, b.to_lambda(a), q)
            except DivergenceError:
                out.append(None)
                continue
            lar = q[model.kernel.ij + 5] - q0[model.kernel.ij + 5]
            out.append({"d": {n: lm[n] - lm0[n] for n in lm}, "larynx": lar})
        effects[name] = out
    return model, b, q0, f0, effects


def _reached(eff):
    """The commands with an equilibrium at both -4 and +4 SD."""
    return [n for n in COMMANDS if None not in eff[n]]


def _both(eff, name):
    """The equilibria at +4 and -4 SD of ``name``; fails saying which side has none."""
    missing = [side for side, e in zip(("+", "-"), eff[name]) if e is None]
    assert not missing, f"no equilibrium at {'/'.join(missing)}{AMP} SD of {name}"
    return eff[name]


@needs_basis
def test_real_basis_matches_the_model(real):
    model, b, *_ = real
    assert sorted(b.fibre_names) == sorted(model.fibre_names)
    assert b.provenance.get("method") and b.provenance.get("fits_file")


#: Why jaw rotation has no equilibrium at +4 SD (measured by continuation in 0.25 SD steps
#: from the neutral posture, 2026-12-21; `vocaltract experiments commands` writes it into
#: docs/results/report.md, Fig. 5): SL6, a single segment between two upper-surface nodes,
#: shortens from 11.0 mm (neutral) to 0.68 mm at +3 SD, and the equilibrium is lost at
#: +3.25 SD. The command lowers SL6's lambda by 4.9 mm per SD, through 0 at +1.7 SD, to
#: -7.4 mm at +3.25 SD: there eq. 2 pulls with rho (exp(-c lambda) - 1) = 3.7 N even at zero
#: length, more than the 3.55 N with which the linear tongue (the paper's: "linear and
#: isotropic", Sec. I B), scaled from the last equilibrium, resists a full collapse. The
#: paper's equations under that lambda have no posture either; the lambda is the basis's.
SEGMENT_COLLAPSE = ("no static equilibrium at +4 SD of jaw_rotation: SL6's segment between "
                    "two upper nodes collapses (0.68 mm at +3 SD, none at +3.25 SD)")


@needs_basis
def test_jaw_rotation_has_no_equilibrium_at_plus_4_sd(real):
    """The finding of SEGMENT_COLLAPSE, asserted as such: at +4 SD of jaw_rotation the
    continuation breaks down, at -4 SD it does not."""
    *_, eff = real
    plus, minus = eff["jaw_rotation"]
    assert plus is None, SEGMENT_COLLAPSE
    assert minus is not None


@needs_basis
def test_jaw_protrusion_moves_the_incisor_forward_and_back(real):
    """Protrusion along the articular eminence: MN moves mostly horizontally, forward at
    +4 SD and back at -4 SD."""
    *_, eff = real
    for sign, e in zip((+1, -1), _both(eff, "jaw_protrusion")):
        pro = e["d"]["MN"]
        assert abs(pro[0]) > abs(pro[1]), pro
        assert np.sign(pro[0]) == sign, pro


@needs_basis
def test_jaw_rotation_closing_moves_the_incisor_up(real):
    """Rotation about the condyle, far behind MN: at -4 SD (closing) MN moves mostly
    vertically, upward (+4 SD has no equilibrium, see above)."""
    *_, eff = real
    rot = eff["jaw_rotation"][1]
    assert rot is not None, f"no equilibrium at -{AMP} SD of jaw_rotation"
    rot = rot["d"]["MN"]
    assert abs(rot[1]) > abs(rot[0]), rot
    assert rot[1] > 0, rot


@needs_basis
def test_jaw_rotation_moves_the_incisor_vertically_most(real):
    """Among the equilibria found (both sides of every other command, the -4 SD side of
    jaw_rotation), the largest vertical MN displacement is jaw rotation's."""
    *_, eff = real
    vert = {n: max(abs(e["d"]["MN"][1]) for e in eff[n] if e is not None)
            for n in COMMANDS if any(e is not None for e in eff[n])}
    assert max(vert, key=vert.get) == "jaw_rotation", vert


@needs_basis
def test_larynx_command_moves_the_larynx(real):
    _, _, _, _, eff = real
    plus, minus = (e["larynx"] for e in _both(eff, "larynx_height"))
    assert plus > 0 > minus, (plus, minus)
    moved = {n: max(abs(e["larynx"]) for e in eff[n]) for n in _reached(eff)}
    assert max(moved, key=moved.get) == "larynx_height", moved


@needs_basis
@pytest.mark.parametrize("name, mark, axis", [("tongue_dorsum", "TD", 1),
                                              ("tongue_tip", "TT", 1)])
def test_tongue_commands_move_their_landmark(real, name, mark, axis):
    _, _, _, _, eff = real
    plus, minus = (e["d"][mark][axis] for e in _both(eff, name))
    assert plus > 0 > minus, (name, plus, minus)         # named sign, opposite at +-4 SD
    # among the tongue commands, this one moves its landmark coordinate the most
    tongue = ("tongue_dorsum", "tongue_tip", "tongue_body")
    moved = {n: max(abs(e["d"][mark][axis]) for e in eff[n]) for n in tongue
             if n in _reached(eff)}
    assert max(moved, key=moved.get) == name, moved


@needs_basis
def test_tongue_body_advances_and_retracts_the_tongue(real):
    """Sec. II A: "the tongue body command advances and retracts the tongue": at +4 SD TB
    and TD move forward, at -4 SD back, TB mostly horizontally."""
    _, _, _, _, eff = real
    for sign, e in zip((+1, -1), _both(eff, "tongue_body")):
        for mark in ("TB", "TD"):
            assert np.sign(e["d"][mark][0]) == sign, (mark, e["d"][mark])
        assert abs(e["d"]["TB"][0]) > abs(e["d"]["TB"][1]), e["d"]["TB"]


#: The finding of TIP_MOVES_THE_BLADE (measured on the committed basis, 2026-12-21, static
#: equilibria by continuation): TB's horizontal displacement at -4/+4 SD is 6.2/13.9 mm under
#: tongue_tip, 11.8/10.7 mm under tongue_body; at the naming amplitude, +-0.5 SD
#: (vocaltract.inversion.factors.IDENTIFY_AMPLITUDE_SD), 1.7-1.9 mm against 1.9-2.0 mm.
#: TB is the blade, the landmark next to the tip: raising the tip pulls it back and up
#: (-13.9, +9.0 mm at +4 SD), and the tip's effect grows faster with the amplitude than the
#: body command's. The paper does not say which command moves TB most: its words are that
#: the tip command raises and lowers the tip "with almost no effect on the posterior profile
#: of the tongue" and that the body command "advances and retracts the tongue" (both hold
#: here: test_tongue_tip_leaves_the_dorsum_nearly_still, the test above).
TIP_MOVES_THE_BLADE = ("at +-4 SD the blade landmark TB moves more horizontally under "
                       "tongue_tip than under tongue_body")


@needs_basis
def test_tongue_tip_moves_the_blade_horizontally_more_than_tongue_body_does(real):
    """The finding of TIP_MOVES_THE_BLADE, asserted as such, with the naming it comes from:
    at +-4 SD tongue_tip's largest horizontal TB displacement exceeds tongue_body's."""
    _, _, _, _, eff = real
    moved = {n: max(abs(e["d"]["TB"][0]) for e in _both(eff, n))
             for n in ("tongue_tip", "tongue_body")}
    assert moved["tongue_tip"] > moved["tongue_body"], (TIP_MOVES_THE_BLADE, moved)


@needs_basis
def test_tongue_tip_leaves_the_dorsum_nearly_still(real):
    """Sec. II A: the tip command raises and lowers the tip "with almost no effect on the
    posterior profile of the tongue": at +-4 SD TD moves less than a third as far as TT,
    and less than half as far as under the dorsum command."""
    _, _, _, _, eff = real
    tip = _both(eff, "tongue_tip")
    td = max(np.hypot(*e["d"]["TD"]) for e in tip)
    tt = max(np.hypot(*e["d"]["TT"]) for e in tip)
    dorsum = max(np.hypot(*e["d"]["TD"]) for e in _both(eff, "tongue_dorsum"))
    assert td < tt / 3 and td < dorsum / 2, (td, tt, dorsum)


@needs_basis
def test_cocontraction_raises_every_fibre_force(real):
    """Sec. II A: cocontraction raises the force of every modelled muscle, here of every
    fibre, from the neutral posture through 25 % (the paper's level of Sec. II D), 50 % and
    100 %, static equilibria continued from one level to the next; and 100 % is where the
    first fibre's static force (eq. 2, unsaturated) reaches f_max (Sec. II D)."""
    from vocaltract.inversion.factors import static_posture
    from vocaltract.physics.kinematics import fibre_kinematics

    model, b, q0, f0, _ = real
    a = np.zeros(7)
    q, previous = q0, f0
    for level in (0.25, 0.5, 1.0):
        a[-1] = level
        q, _, f = static_posture(model, b.to_lambda(a), q)
        assert np.all(f > previous), (level, [n for n, x, y in zip(model.fibre_names, f,
                                                                     previous) if not x > y])
        previous = f
    k = model.kernel
    ratios = []
    for level in (0.98, 1.02):
        a[-1] = level
        lam = b.to_lambda(a)
        q, _, _ = static_posture(model, lam, q)
        length, _ = fibre_kinematics(k, q, np.zeros_like(q))
        raw = k.rho * np.expm1(k.c * np.maximum(length - lam, 0.0))
        ratios.append(float(np.max(raw / k.f_max)))
    assert ratios[0] < 1.0 <= ratios[1], ratios
