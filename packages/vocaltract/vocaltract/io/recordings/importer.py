"""``vocaltract import``: a recording in, the model frame's observation files out.

::

    vocaltract import FORMAT FILE... [--palate FILE] [--map FILE.yaml]
                      [--registration FILE] [--missing skip|interpolate] --out DIR [--json]

FORMAT is ``pos`` (Carstens AG50x), ``tsv`` (NDI Wave / generic EMA), ``xrmb`` (Wisconsin
``.txy``; default map ``config/recordings/xrmb.yaml``) or ``points`` (point tables,
DeepLabCut). The FILEs are trials of one session, read with one map (:mod:`sensor_map`),
their missing samples skipped or interpolated (:mod:`recording`), head-corrected and put in
the midsagittal plane (:mod:`head`), then mapped to the model frame by the registration
(:mod:`registration`) computed from ``--palate`` and the upper incisor, or reused from
``--registration``. DIR receives:

- ``frames/NNNNNN.json``, one per frame, numbered from 000000 in order::

      {"time_s": t, "points": {"<name>": [x, y], ...}, "incisor": [x, y] | null,
       "larynx_height": y | null, "other": {"<name>": [x, y], ...}}

  model frame, metres: ``points`` the sensors of role ``tongue`` present in the sample,
  ``incisor`` the (first) sensor of role ``incisor``, ``larynx_height`` the y of the sensor
  of role ``larynx``, ``other`` the ``lip``, ``mandible`` and ``other`` sensors (not
  fitted). ``time_s`` is the sample's time in its own file. A sample without any tongue
  point is not written (counted as ``skipped_frames``).
- ``registration.yaml``: the transform, its sources, residuals and head correction.
- ``sequence.json``: ``format``, ``source_files``, ``rate_hz``, ``points`` (name -> role,
  every mapped sensor), ``missing`` (per file and sensor: missing, interpolated,
  left_missing), ``missing_mode``, ``skipped_frames`` (per file), ``head_correction``,
  ``registration`` (the file and its residuals) and ``frames``, the list of
  ``{"time_s", "file", "trial"}`` in order (``trial``: index of the source file).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from vocaltract.errors import RecordingError
from vocaltract.io.recordings.head import HeadFrame, head_correct, reference_pose
from vocaltract.io.recordings.points import read_points
from vocaltract.io.recordings.pos import read_pos
from vocaltract.io.recordings.recording import (DEFAULT_MAX_GAP_S, MISSING_MODES, Recording,
                                                handle_missing)
from vocaltract.io.recordings.registration import (fit_similarity, read_registration,
                                                   read_trace, registration_document,
                                                   write_registration)
from vocaltract.io.recordings.sensor_map import SensorMap, load_sensor_map
from vocaltract.io.recordings.tsv import read_tsv
from vocaltract.io.recordings.xrmb import read_txy
from vocaltract.paths import CONFIG_DIR, display_path

READERS = {"pos": read_pos, "tsv": read_tsv, "xrmb": read_txy, "points": read_points}
"""The reader of each FORMAT."""

DEFAULT_MAPS = {"xrmb": CONFIG_DIR / "recordings/xrmb.yaml"}
"""Maps used without ``--map`` (formats whose sensor names are fixed)."""

NOT_FITTED = ("lip", "mandible", "other")
"""Roles written to a frame's ``other``."""


def _read_session(fmt: str, files, smap: SensorMap, missing: str):
    """(recordings, missing reports) of the trials, gaps handled."""
    max_gap = DEFAULT_MAX_GAP_S if smap.max_gap_s is None else smap.max_gap_s
    out = [handle_missing(READERS[fmt](f, smap), missing, max_gap) for f in files]
    return [r for r, _ in out], [m for _, m in out]


def _head_frame(fmt: str, smap: SensorMap, dim: int, correct, missing: str) -> HeadFrame:
    """The map's head frame (module :mod:`head`); a bite-plate trial is read, corrected by
    ``correct`` and averaged."""
    spec = smap.head_frame
    if "axes" in spec:
        return HeadFrame.from_axes(spec["axes"], dim, smap.path)
    if "bite_plate" in spec:
        bp = spec["bite_plate"]
        if not isinstance(bp, dict) or not {"file", "front", "back", "left"} <= set(bp):
            raise RecordingError(smap.path, "expected {file, front, back, left}",
                                 field="head_frame.bite_plate")
        trial, _ = _read_session(fmt, [smap.resolve(bp["file"])], smap, missing)
        trial = correct(trial[0])
        pts = []
        for key in ("front", "back", "left"):
            if bp[key] not in trial.sensors:
                raise RecordingError(smap.path, "not a sensor of the map",
                                     field=f"head_frame.bite_plate.{key}")
            pts.append(np.nanmean(trial.sensors[bp[key]], axis=0))
        return HeadFrame.from_plane_points(*pts, source=f"bite plate {bp['file']}")
    if {"front", "back", "left"} <= set(spec):
        pts = [np.asarray(spec[k], float) * smap.metres_per_unit
               for k in ("front", "back", "left")]
        return HeadFrame.from_plane_points(*pts, source="occlusal plane points of the map")
    if dim == 2:
        return HeadFrame.from_axes(["x", "y"], 2, smap.path)
    raise RecordingError(smap.path, "a 3-D recording needs head_frame: axes, front/back/left "
                         "or bite_plate", field="head_frame")


def _upper_incisor(smap: SensorMap, planar: list[dict[str, np.ndarray]]):
    """(head-frame upper incisor (2,) m or None, where it came from)."""
    names = smap.names("upper_incisor")
    if names:
        xy = np.vstack([p[names[0]] for p in planar])
        if np.isnan(xy).all():
            raise RecordingError(smap.path, "the upper incisor sensor is never present",
                                 field=f"sensors.{names[0]}")
        return np.nanmean(xy, axis=0), f"sensor {names[0]} (mean over the trials)"
    if smap.upper_incisor is not None:
        return np.asarray(smap.upper_incisor) * smap.metres_per_unit, "map upper_incisor"
    return None, "none (palate only)"


def import_recordings(fmt: str, files, out: str | Path, palate=None, map_path=None,
                      registration=None, missing: str = "skip") -> dict:
    """Run ``vocaltract import`` (module docstring); returns the summary it prints."""
    if fmt not in READERS:
        raise RecordingError(fmt, f"unknown format; expected one of {', '.join(READERS)}")
    if map_path is None and fmt not in DEFAULT_MAPS:
        raise RecordingError(fmt, "this format needs --map FILE.yaml (sensor names, roles)")
    smap = load_sensor_map(map_path or DEFAULT_MAPS[fmt])
    if registration is None and palate is None:
        raise RecordingError(files[0], "give --palate FILE (to register) or --registration "
                             "FILE (to reuse a registration)")
    recs, missing_reports = _read_session(fmt, files, smap, missing)
    reused = read_registration(registration) if registration else None
    head_report, correct = None, (lambda r: r)
    if smap.references:
        kept = (reused[1].get("head_correction") or {}).get("reference_pose_m") \
            if reused else None
        if kept:
            pose = np.array([kept[r] for r in smap.references], float)
        else:
            pose = reference_pose(recs[0], smap.references, smap.reference_sample)

        def correct(r: Recording) -> Recording:
            return head_correct(r, smap.references, pose)[0]

        reports = [head_correct(r, smap.references, pose) for r in recs]
        recs = [r for r, _ in reports]
        head_report = {"references": list(smap.references),
                       "reference_pose_m": {n: p.tolist() for n, p in zip(smap.references,
                                                                          pose)},
                       "reference": (f"registration {registration}" if kept else
                                     f"sample {smap.reference_sample} of {recs[0].source}"),
                       "per_file": [rep for _, rep in reports]}
    frame = (HeadFrame.from_dict(reused[1].get("head_frame") or {}, str(registration))
             if reused else _head_frame(fmt, smap, recs[0].dim, correct, missing))
    planar = [{n: frame.project(xyz) for n, xyz in r.sensors.items()} for r in recs]
    if reused:
        sim, doc = reused
        residuals = doc.get("residuals")
    else:
        ui, ui_from = _upper_incisor(smap, planar)
        trace = read_trace(palate, smap.metres_per_unit, smap.missing_code)
        if trace.shape[1] != frame.matrix.shape[1]:
            trace = frame.project(trace) if trace.shape[1] == 3 else trace
        sim, residuals = fit_similarity(trace, ui)
        doc = registration_document(
            sim, frame.to_dict(), head_report,
            {"palate": str(palate), "palate_points": len(trace),
             "upper_incisor_m": None if ui is None else ui.tolist(),
             "upper_incisor_from": ui_from,
             "model_palate": "Maeda PB mean wall, grid lines 14..30, and the mean upper "
                             "incisor reference (data/maeda_pb/pb1_spec.json)"}, residuals)
    out = Path(out)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    write_registration(out / "registration.yaml", doc)
    tongue, others = smap.names("tongue"), smap.names(*NOT_FITTED)
    incisor, larynx = smap.names("incisor")[:1], smap.names("larynx")[:1]
    frames, skipped = [], []
    for trial, (rec, plane) in enumerate(zip(recs, planar)):
        model = {n: sim.apply(xy) for n, xy in plane.items()}
        n_skip = 0
        for k, t in enumerate(rec.times):
            def present(names):
                return {n: model[n][k].tolist() for n in names if not np.isnan(model[n][k]).any()}
            points = present(tongue)
            if not points:
                n_skip += 1
                continue
            inc, lar = present(incisor), present(larynx)
            name = f"{len(frames):06d}.json"
            (out / "frames" / name).write_text(json.dumps({
                "time_s": float(t), "points": points,
                "incisor": next(iter(inc.values()), None),
                "larynx_height": next(iter(lar.values()), [None, None])[1],
                "other": present(others)}))
            frames.append({"time_s": float(t), "file": f"frames/{name}", "trial": trial})
        skipped.append(n_skip)
    sequence = {
        "format": fmt, "source_files": [str(f) for f in files],
        "map": display_path(smap.path), "rate_hz": recs[0].rate_hz,
        "points": {n: s.role for n, s in smap.sensors.items()}, "missing_mode": missing,
        "missing": {str(f): m for f, m in zip(files, missing_reports)},
        "skipped_frames": {str(f): n for f, n in zip(files, skipped)},
        "head_correction": head_report,
        "registration": {"file": "registration.yaml",
                         "reused_from": None if registration is None else str(registration),
                         "residuals": residuals},
        "frames": frames}
    (out / "sequence.json").write_text(json.dumps(sequence, indent=1))
    return {"out": str(out), "frames": len(frames), "skipped_frames": sum(skipped),
            "missing": sequence["missing"], "residuals": residuals,
            "transform": doc["transform"]}


def cmd_import(args) -> int:
    try:
        summary = import_recordings(args.format, args.files, args.out, palate=args.palate,
                                    map_path=args.map, registration=args.registration,
                                    missing=args.missing)
    except RecordingError as exc:
        raise SystemExit(f"vocaltract import: {exc}") from None
    if args.json:
        json.dump(summary, sys.stdout)
        sys.stdout.write("\n")
        return 0
    res = summary["residuals"] or {}
    print(f"{summary['frames']} frames in {summary['out']}/frames "
          f"({summary['skipped_frames']} samples without a tongue point skipped)")
    for f, per in summary["missing"].items():
        gone = {n: m["missing"] for n, m in per.items() if m["missing"]}
        print(f"  {f}: missing samples {gone or 'none'}")
    if res:
        inc = res.get("incisor_m")
        print(f"registration residuals: palate RMS {1e3 * res['palate_rms_m']:.2f} mm, max "
              f"{1e3 * res['palate_max_m']:.2f} mm"
              + ("" if inc is None else f", upper incisor {1e3 * inc:.2f} mm"))
    return 0


def register(sub) -> None:
    """Add ``vocaltract import`` to the subparsers ``sub``."""
    p = sub.add_parser("import", help="EMA / XRMB / point-table recordings -> model-frame "
                                      "observation frames (frames/, sequence.json)")
    p.add_argument("format", choices=sorted(READERS))
    p.add_argument("files", nargs="+", metavar="FILE", help="trials of one session")
    p.add_argument("--palate", help="palate trace: x y per line, the recording's units")
    p.add_argument("--map", help="sensor map YAML (default for xrmb: config/recordings/"
                                 "xrmb.yaml)")
    p.add_argument("--registration", help="reuse this registration.yaml instead of "
                                          "registering again")
    p.add_argument("--missing", choices=MISSING_MODES, default="skip",
                   help="missing samples: leave them out (skip) or fill short gaps "
                        "(interpolate, up to the map's max_gap_s)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--json", action="store_true", help="print a summary as one JSON object")
    p.set_defaults(func=cmd_import)
