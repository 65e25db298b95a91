"""The readers of ``vocaltract.io.recordings``: each format written here from known values
(missing samples included) and read back; truncated and malformed files give one-line
errors naming the file, the sample and the field; the missing-sample handling."""

import struct

import numpy as np
import pytest

from vocaltract.errors import RecordingError
from vocaltract.io.recordings.importer import DEFAULT_MAPS
from vocaltract.io.recordings.points import read_points
from vocaltract.io.recordings.pos import read_pos
from vocaltract.io.recordings.recording import handle_missing
from vocaltract.io.recordings.sensor_map import load_sensor_map, parse_sensor_map
from vocaltract.io.recordings.tsv import read_tsv
from vocaltract.io.recordings.xrmb import PELLETS, read_txy

RNG = np.random.default_rng(27)


def _one_line(exc, *parts):
    text = str(exc.value)
    assert "\n" not in text, text
    for part in parts:
        assert part in text, (part, text)


def _smap(tmp_path, text):
    path = tmp_path / "map.yaml"
    path.write_text(text)
    return load_sensor_map(path)


def _points_file(tmp_path, name, lines, header, sources):
    """Write the point table ``lines``; (path, map of ``header`` + TT, ... = ``sources``)."""
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    roles = "".join(f"  {n}: {{role: tongue, source: {s}}}\n" for n, s in sources.items())
    return path, _smap(tmp_path, header + "sensors:\n" + roles)


# --------------------------------------------------------------------------- XRMB .txy

def _xrmb_values(n=12):
    t_ms = 10.0 + 6.866 * np.arange(n)
    um = {p: np.round(RNG.uniform(-60000, 20000, (n, 2))) for p in PELLETS}
    return t_ms, um


def _write_txy(path, t_ms, um, missing=()):
    lines = []
    for k, t in enumerate(t_ms):
        cells = [f"{t:.3f}"]
        for p in PELLETS:
            cells += (["1000000", "1000000"] if (p, k) in missing
                      else [f"{v:.1f}" for v in um[p][k]])
        lines.append("  ".join(cells))
    path.write_text("\n".join(lines) + "\n")


def test_xrmb_round_trip_with_its_missing_code(tmp_path):
    t_ms, um = _xrmb_values()
    missing = {("T2", 3), ("T2", 4), ("MNI", 0)}
    path = tmp_path / "tp001.txy"
    _write_txy(path, t_ms, um, missing)
    rec = read_txy(path, load_sensor_map(DEFAULT_MAPS["xrmb"]))
    np.testing.assert_allclose(rec.times, t_ms * 1e-3, rtol=0, atol=1e-12)
    assert rec.rate_hz == pytest.approx(1000 / 6.866)
    assert set(rec.sensors) == set(PELLETS) and rec.dim == 2
    for p in PELLETS:
        want = um[p] * 1e-6
        for q, k in missing:
            if q == p:
                want[k] = np.nan
        np.testing.assert_allclose(rec.sensors[p], want, rtol=0, atol=1e-12)
    counts = rec.missing_counts()
    assert counts["T2"] == 2 and counts["MNI"] == 1 and counts["T1"] == 0


def test_xrmb_truncated_and_malformed_rows_name_sample_and_field(tmp_path):
    t_ms, um = _xrmb_values(6)
    path = tmp_path / "cut.txy"
    _write_txy(path, t_ms, um)
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:4] + [" ".join(lines[4].split()[:10])]) + "\n")
    smap = load_sensor_map(DEFAULT_MAPS["xrmb"])
    with pytest.raises(RecordingError) as exc:
        read_txy(path, smap)
    _one_line(exc, "cut.txy", "sample 4", "field T3 y", "expected 17 fields, got 10")
    cells = lines[2].split()
    cells[8] = "12x4"
    path.write_text("\n".join(lines[:2] + [" ".join(cells)] + lines[3:]) + "\n")
    with pytest.raises(RecordingError) as exc:
        read_txy(path, smap)
    _one_line(exc, "cut.txy", "sample 2", "field T2 y", "'12x4'")


# --------------------------------------------------------------------------- Carstens .pos

def _pos_block(n, channels):
    block = RNG.uniform(-80, 80, (n, channels, 7)).astype("<f4")
    block[:, :, 5] = RNG.uniform(0, 10, (n, channels))          # rms
    return block


def _ag501_header(channels, rate):
    lines = [f"NumberOfChannels={channels}", f"SamplingFrequencyHz={rate}",
             "Calibration=unknown"]
    body = ("\n".join(lines) + "\n").encode()
    first = b"AG50xDATA_V003\n"
    length = len(first) + 9 + len(body)                        # 8 digits + newline
    return first + f"{length:08d}\n".encode() + body


def test_pos_ag501_header_round_trip_with_nan_and_rms_limit(tmp_path):
    block = _pos_block(20, 16)
    block[5, 2, :3] = np.nan                                    # channel 3 lost at sample 5
    block[7, 0, 5] = 50.0                                       # channel 1 rms too large
    path = tmp_path / "0001.pos"
    path.write_bytes(_ag501_header(16, 250) + block.tobytes())
    smap = _smap(tmp_path, "unit: mm\nrms_max: 30\nsensors:\n"
                           "  TT: {role: tongue, source: 1}\n  TD: {role: tongue, source: 3}\n"
                           "  NAS: {role: reference, source: 16}\n")
    rec = read_pos(path, smap)
    assert rec.rate_hz == 250 and rec.notes["channels"] == 16
    np.testing.assert_allclose(rec.times, np.arange(20) / 250)
    for name, ch in (("TT", 0), ("TD", 2), ("NAS", 15)):
        want = block[:, ch, :3].astype(float) * 1e-3
        if name == "TT":
            want[7] = np.nan
        np.testing.assert_array_equal(rec.sensors[name], want)
    assert rec.missing_counts() == {"TT": 1, "TD": 1, "NAS": 0}


def test_pos_headerless_ag500_takes_channels_and_rate_from_the_map(tmp_path):
    block = _pos_block(9, 12)
    path = tmp_path / "old.pos"
    path.write_bytes(block.tobytes())
    text = "channels: 12\nrate_hz: 200\nsensors:\n  TB: {role: tongue, source: 12}\n"
    rec = read_pos(path, _smap(tmp_path, text))
    np.testing.assert_array_equal(rec.sensors["TB"], block[:, 11, :3].astype(float) * 1e-3)
    np.testing.assert_allclose(rec.times, np.arange(9) / 200)
    with pytest.raises(RecordingError) as exc:
        read_pos(path, _smap(tmp_path, "sensors:\n  TB: {role: tongue, source: 12}\n"))
    _one_line(exc, "old.pos", "channels", "rate_hz")


def test_pos_truncated_names_the_sample_channel_and_value(tmp_path):
    block = _pos_block(4, 12)
    path = tmp_path / "cut.pos"
    # 3 whole samples, then channels 1..4 of the fourth and 2 values of channel 5
    path.write_bytes(_ag501_header(12, 250) + block.tobytes()[:(3 * 84 + 4 * 7 + 2) * 4])
    with pytest.raises(RecordingError) as exc:
        read_pos(path, _smap(tmp_path, "sensors:\n  TT: {role: tongue, source: 1}\n"))
    _one_line(exc, "cut.pos", "sample 3", "field channel 5 z", "truncated")
    path.write_bytes(block.tobytes())
    with pytest.raises(RecordingError) as exc:
        read_pos(path, _smap(tmp_path, "channels: 12\nrate_hz: 200\nsensors:\n"
                                       "  TT: {role: tongue, source: 13}\n"))
    _one_line(exc, "map.yaml", "field sensors.TT.source", "1..12")


# --------------------------------------------------------------------------- EMA .tsv

def test_tsv_round_trip_both_column_namings_and_empty_cells(tmp_path):
    n = 8
    t = 0.5 + np.arange(n) / 400
    tt, tb = RNG.uniform(-50, 50, (n, 3)), RNG.uniform(-50, 50, (n, 3))
    header = ["Time", "TT X", "TT Y", "TT Z", "Status", "TB_x", "TB_y", "TB_z"]
    lines = ["\t".join(header)]
    for k in range(n):
        cells = [f"{t[k]:.6f}", *(f"{v:.6f}" for v in tt[k]), "OK",
                 *(f"{v:.6f}" for v in tb[k])]
        if k == 2:
            cells[5:8] = ["", "", ""]                          # TB lost
        lines.append("\t".join(cells))
    path = tmp_path / "wave.tsv"
    path.write_text("\n".join(lines) + "\n")
    smap = _smap(tmp_path, "sensors:\n  TT: tongue\n  TB: {role: tongue}\n")
    rec = read_tsv(path, smap)
    np.testing.assert_allclose(rec.times, t, atol=1e-9)
    assert rec.rate_hz == pytest.approx(400)
    np.testing.assert_allclose(rec.sensors["TT"], tt * 1e-3, atol=1e-9)
    tb_m = tb * 1e-3
    tb_m[2] = np.nan
    np.testing.assert_allclose(rec.sensors["TB"], tb_m, atol=1e-9)
    assert rec.missing_counts() == {"TT": 0, "TB": 1}
    lines[4] = lines[4].replace(f"{tt[3][1]:.6f}", "bad", 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError) as exc:
        read_tsv(path, smap)
    _one_line(exc, "wave.tsv", "sample 3", "field TT Y", "'bad'")
    path.write_text("\n".join(lines[:3] + ["\t".join(lines[3].split("\t")[:3])]) + "\n")
    with pytest.raises(RecordingError) as exc:
        read_tsv(path, smap)
    _one_line(exc, "wave.tsv", "sample 2", "field TT Z", "truncated")
    with pytest.raises(RecordingError) as exc:
        read_tsv(path, _smap(tmp_path, "sensors:\n  TD: tongue\n"))
    _one_line(exc, "wave.tsv", "field sensors.TD", "no column for 'TD'")


# --------------------------------------------------------------------------- point tables

def test_points_plain_table_with_likelihood_threshold(tmp_path):
    n = 6
    xy = RNG.uniform(0, 600, (n, 4))
    like = np.array([0.99, 0.2, 0.95, 0.9, 0.5, 1.0])
    lines = ["frame,tip_x,tip_y,tip_likelihood,dorsum_x,dorsum_y"]
    for k in range(n):
        lines.append(f"{k + 10},{xy[k, 0]},{xy[k, 1]},{like[k]},{xy[k, 2]},{xy[k, 3]}")
    path, smap = _points_file(tmp_path, "us.csv", lines,
                              "unit: 0.0002\nrate_hz: 60\nlikelihood_threshold: 0.8\n",
                              {"TT": "tip", "TD": "dorsum"})
    rec = read_points(path, smap)
    np.testing.assert_allclose(rec.times, (np.arange(n) + 10) / 60)
    tip = xy[:, :2] * 2e-4
    tip[like < 0.8] = np.nan
    np.testing.assert_allclose(rec.sensors["TT"], tip)
    np.testing.assert_allclose(rec.sensors["TD"], xy[:, 2:] * 2e-4)
    assert rec.notes["below_likelihood"] == {"TT": 2}


def test_points_deeplabcut_multirow_header(tmp_path):
    n = 5
    vals = RNG.uniform(0, 500, (n, 2, 2))
    like = RNG.uniform(0.0, 1.0, (n, 2))
    lines = ["scorer,DLC_resnet50_tongueJan1,DLC_resnet50_tongueJan1,DLC_resnet50_tongueJan1,"
             "DLC_resnet50_tongueJan1,DLC_resnet50_tongueJan1,DLC_resnet50_tongueJan1",
             "bodyparts,tip,tip,tip,blade,blade,blade",
             "coords,x,y,likelihood,x,y,likelihood"]
    for k in range(n):
        lines.append(",".join([str(k)] + [f"{v}" for p in range(2)
                                          for v in (*vals[k, p], like[k, p])]))
    path, smap = _points_file(tmp_path, "dlc.csv", lines, "unit: mm\nrate_hz: 100\n",
                              {"TT": "tip", "TB": "blade"})
    rec = read_points(path, smap)
    np.testing.assert_allclose(rec.times, np.arange(n) / 100)
    for name, p in (("TT", 0), ("TB", 1)):
        want = vals[:, p] * 1e-3
        want[like[:, p] < 0.6] = np.nan                       # DeepLabCut's default pcutoff
        np.testing.assert_allclose(rec.sensors[name], want)
    path.write_text("\n".join(lines[:5] + [lines[5].rsplit(",", 2)[0]]) + "\n")
    with pytest.raises(RecordingError) as exc:
        read_points(path, smap)
    _one_line(exc, "dlc.csv", "sample 5", "field blade_y", "truncated")


# --------------------------------------------------------------------------- missing samples

def test_interpolate_fills_short_inner_gaps_only():
    from vocaltract.io.recordings.recording import Recording

    t = np.arange(20) * 0.01
    line = np.column_stack([2 * t + 1, -t])                     # linear: interpolation exact
    xy = line.copy()
    xy[3:5] = np.nan                                            # 30 ms gap: filled
    xy[8:14] = np.nan                                           # 70 ms gap: left
    xy[0] = np.nan                                              # at the start: left
    xy[19, 1] = np.nan                                          # one coordinate: missing
    rec = Recording(times=t, sensors={"TT": xy}, source="mem", rate_hz=100, format="tsv")
    skipped, report = handle_missing(rec, "skip")
    assert report["TT"] == {"missing": 10, "interpolated": 0, "left_missing": 10}
    assert np.isnan(skipped.sensors["TT"][19]).all()
    filled, report = handle_missing(rec, "interpolate", max_gap_s=0.05)
    assert report["TT"] == {"missing": 10, "interpolated": 2, "left_missing": 8}
    np.testing.assert_allclose(filled.sensors["TT"][3:5], line[3:5], atol=1e-15)
    assert np.isnan(filled.sensors["TT"][[0, *range(8, 14), 19]]).all()
    np.testing.assert_array_equal(filled.sensors["TT"][5:8], line[5:8])


def test_bad_sensor_maps_give_one_line_errors(tmp_path):
    with pytest.raises(RecordingError) as exc:
        parse_sensor_map({"sensors": {"TT": {"role": "tounge"}}}, tmp_path / "m.yaml")
    _one_line(exc, "m.yaml", "field sensors.TT.role", "tongue")
    with pytest.raises(RecordingError) as exc:
        parse_sensor_map({"unit": "inch", "sensors": {"TT": "tongue"}}, "m.yaml")
    _one_line(exc, "field unit", "'inch'")
    with pytest.raises(RecordingError) as exc:
        parse_sensor_map({"sensors": {"TT": "tongue", "A": "reference"},
                          "head_correction": {"references": ["A", "TT"]}}, "m.yaml")
    _one_line(exc, "field head_correction.references", "at least 3")
    assert load_sensor_map(DEFAULT_MAPS["xrmb"]).names("tongue") == ["T1", "T2", "T3", "T4"]


def test_a_pos_header_without_the_rate_is_refused(tmp_path):
    path = tmp_path / "h.pos"
    body = b"NumberOfChannels=2\n"
    path.write_bytes(b"AG50xDATA_V003\n" + f"{15 + 9 + len(body):08d}\n".encode() + body
                     + struct.pack("<14f", *range(14)))
    with pytest.raises(RecordingError) as exc:
        read_pos(path, _smap(tmp_path, "sensors:\n  TT: {role: tongue, source: 1}\n"))
    _one_line(exc, "h.pos", "SamplingFrequencyHz")
