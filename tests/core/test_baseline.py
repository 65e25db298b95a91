"""``vocaltract bench sim --baseline REF``: REF's core extracted from git, the timings of
alternating rounds reduced to the best of each and their ratio."""

import subprocess

import pytest

from vocaltract.analysis import baseline
from vocaltract.errors import ConfigError
from vocaltract.paths import checkout_root

pytestmark = pytest.mark.skipif(checkout_root() is None, reason="needs the git checkout")


def test_extract_writes_the_refs_core(tmp_path):
    """HEAD's core, configuration and data land under the folder, with HEAD's commit id;
    the core's package-data links resolve inside the extracted tree."""
    sha = baseline.extract("HEAD", tmp_path)
    head = subprocess.run(["git", "-C", str(checkout_root()), "rev-parse", "HEAD"],
                          capture_output=True, text=True, check=True).stdout.strip()
    assert sha == head
    core = tmp_path / "packages" / "vocaltract" / "vocaltract"
    assert (core / "physics" / "integrate.py").is_file()
    assert (core / "_config" / "model.yaml").resolve().is_relative_to(tmp_path.resolve())
    assert (core / "_data" / "pb_geometry.yaml").resolve().is_file()


def test_an_unknown_ref_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match="--baseline no-such-ref"):
        baseline.extract("no-such-ref", tmp_path)


def test_compare_takes_the_best_round_of_each_and_their_ratio(monkeypatch):
    """The table holds, per mesh, the smallest time of each core over the rounds (rounds
    alternate: baseline, this, baseline, this) and this / baseline."""
    calls = []
    times = iter([40.0, 22.0, 36.0, 25.0])      # baseline, this, baseline, this

    def fake(core, meshes, log=None):
        calls.append("baseline" if core is not None else "this")
        t = next(times)
        return {"6x8": {"us_per_step": t, "cpu_us_per_step": t - 1.0}}
    monkeypatch.setattr(baseline, "time_core", fake)
    result = baseline.compare("HEAD", [(6, 8, 0.1)], rounds=2)
    assert calls == ["baseline", "this", "baseline", "this"]
    row = result["meshes"]["6x8"]
    assert row["baseline_us_per_step"] == 36.0 and row["this_us_per_step"] == 22.0
    assert row["ratio_wall"] == pytest.approx(22.0 / 36.0)
    assert row["ratio_cpu"] == pytest.approx(21.0 / 35.0)
