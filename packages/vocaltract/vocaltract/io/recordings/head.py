"""The head frame: head-movement correction from reference sensors, and the midsagittal plane.

**Head-movement correction** (3-D EMA). The reference sensors (nasion, mastoids, upper
incisor: coils on the rigid skull) have a reference pose ``P`` (R, 3): a chosen sample of
the first trial, or the pose a registration file keeps for the session. For each sample k
with every reference present, the rotation ``R_k`` and translation ``t_k`` minimising
``sum_r |R_k p_r(k) + t_k - P_r|^2`` (Kabsch 1976: the SVD of the cross-covariance of the
centred point sets, its determinant's sign forced to +1) are applied to every sensor of the
sample: ``x' = R_k x + t_k``. A sample with a reference missing cannot be corrected: all its
sensors become missing (counted). The RMS of the references' fit per sample measures how
rigid they were (a coil come loose shows up there).

**Midsagittal plane** (:class:`HeadFrame`): a linear map from the recording's coordinates
(D = 2 or 3, m) to the 2-D plane of the model, x anterior, y superior:
``p = M (r - o)``, M (2, D). Either signed axes of the recording (``axes: [x, z]``: M picks
and signs two coordinates, o = 0), or three points of the occlusal plane, from a bite-plate
trial or given: ``front`` and ``back`` on the midline, ``left`` anywhere to the speaker's
left; x = unit(front - back), y = the occlusal plane's normal, unit(x cross (left - back))
made orthogonal to x (superior for a left point, as x cross left = up in a right-handed
frame), o = front. The third axis, z = x cross y (to the speaker's right), is out of the
midsagittal plane; its values are reported, not kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vocaltract.errors import RecordingError
from vocaltract.io.recordings.recording import Recording

AXES = ("x", "y", "z")
"""Names of the recording's coordinates in ``axes``."""


def kabsch(points: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rigid transforms taking each set of ``points`` onto ``target``, least squares.

    Parameters
    ----------
    points : ndarray, shape (N, R, 3)
        N sets of R >= 3 corresponding points (m).
    target : ndarray, shape (R, 3)
        The reference pose (m).

    Returns
    -------
    rotation : ndarray, shape (N, 3, 3)
    translation : ndarray, shape (N, 3)
        ``rotation[k] @ points[k, r] + translation[k] ~ target[r]`` (m).
    rms : ndarray, shape (N,)
        RMS distance of the transformed points to the target (m).
    """
    pc = points.mean(axis=1, keepdims=True)
    qc = target.mean(axis=0)
    h = np.einsum("nri,rj->nij", points - pc, target - qc)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("nji,nkj->nik", vt, u)))
    fix = np.ones((len(points), 3))
    fix[:, 2] = np.where(d == 0, 1.0, d)
    rotation = np.einsum("nji,nj,nkj->nik", vt, fix, u)
    translation = qc - np.einsum("nij,nj->ni", rotation, pc[:, 0])
    moved = np.einsum("nij,nrj->nri", rotation, points) + translation[:, None]
    rms = np.sqrt(((moved - target) ** 2).sum(-1).mean(-1))
    return rotation, translation, rms


def reference_pose(recording: Recording, references: tuple[str, ...], sample: int
                   ) -> np.ndarray:
    """(R, 3) positions of the ``references`` at ``sample`` (m); every one must be present."""
    if not 0 <= sample < len(recording):
        raise RecordingError(recording.source, f"reference sample outside the recording "
                             f"(0..{len(recording) - 1})", sample, "head_correction.sample")
    pose = np.array([recording.sensors[r][sample] for r in references])
    if np.isnan(pose).any():
        gone = [r for r, p in zip(references, pose) if np.isnan(p).any()]
        raise RecordingError(recording.source, "a reference sensor is missing in the "
                             "reference pose", sample, ", ".join(gone))
    return pose


def head_correct(recording: Recording, references: tuple[str, ...], pose: np.ndarray
                 ) -> tuple[Recording, dict]:
    """Every sensor of ``recording`` (3-D) moved into the head frame of the reference
    ``pose`` (R, 3) of the ``references``.

    Returns the corrected recording and a report: ``references``, ``uncorrectable_samples``
    (a reference missing), ``fit_rms_m`` (median and max over the samples).
    """
    if recording.dim != 3:
        raise RecordingError(recording.source, "head correction needs 3-D positions",
                             field="head_correction")
    pts = np.stack([recording.sensors[r] for r in references], axis=1)      # (N, R, 3)
    ok = ~np.isnan(pts).any(axis=(1, 2))
    rot = np.full((len(pts), 3, 3), np.nan)
    shift = np.full((len(pts), 3), np.nan)
    rms = np.full(len(pts), np.nan)
    if ok.any():
        rot[ok], shift[ok], rms[ok] = kabsch(pts[ok], np.asarray(pose, float))
    sensors = {name: np.einsum("nij,nj->ni", rot, xyz) + shift
               for name, xyz in recording.sensors.items()}
    report = {"references": list(references), "uncorrectable_samples": int((~ok).sum()),
              "fit_rms_m": {"median": float(np.nanmedian(rms)) if ok.any() else None,
                            "max": float(np.nanmax(rms)) if ok.any() else None}}
    return recording.with_sensors(sensors, head_corrected=True), report


@dataclass(frozen=True)
class HeadFrame:
    """The map ``p = matrix @ (r - origin)`` of recording coordinates r (D,) [m] to the
    midsagittal plane p (2,) [m], x anterior, y superior; ``source`` says how it was made."""

    matrix: np.ndarray
    origin: np.ndarray
    source: str

    def project(self, points: np.ndarray) -> np.ndarray:
        """(..., D) recording points [m] -> (..., 2) midsagittal points [m]."""
        return (np.asarray(points, float) - self.origin) @ self.matrix.T

    def out_of_plane(self, points: np.ndarray) -> np.ndarray:
        """(...,) distance of 3-D points from the midsagittal plane [m] (0 in 2-D)."""
        points = np.asarray(points, float)
        if self.matrix.shape[1] != 3:
            return np.zeros(points.shape[:-1])
        return (points - self.origin) @ np.cross(self.matrix[0], self.matrix[1])

    @classmethod
    def from_axes(cls, axes, dim: int, where: str) -> "HeadFrame":
        """From signed axis names, e.g. ``["-y", "z"]`` (model x, model y)."""
        if not isinstance(axes, (list, tuple)) or len(axes) != 2:
            raise RecordingError(where, f"expected two signed axes like [x, z], got {axes!r}",
                                 field="head_frame.axes")
        m = np.zeros((2, dim))
        for row, name in enumerate(axes):
            name = str(name).strip()
            sign, axis = (-1.0, name[1:]) if name.startswith("-") else (1.0, name.lstrip("+"))
            if axis not in AXES[:dim]:
                raise RecordingError(where, f"expected one of {', '.join(AXES[:dim])} (with an "
                                     f"optional '-'), got {name!r}", field="head_frame.axes")
            m[row, AXES.index(axis)] = sign
        if np.linalg.matrix_rank(m) < 2:
            raise RecordingError(where, f"the two axes must differ, got {axes!r}",
                                 field="head_frame.axes")
        return cls(matrix=m, origin=np.zeros(dim), source=f"axes {list(axes)}")

    @classmethod
    def from_plane_points(cls, front, back, left, source: str) -> "HeadFrame":
        """From the occlusal plane's ``front``, ``back`` (midline) and ``left`` points (3,)."""
        front, back, left = (np.asarray(p, float) for p in (front, back, left))
        x = front - back
        if np.linalg.norm(x) < 1e-6:
            raise RecordingError(source, "front and back coincide", field="head_frame")
        x /= np.linalg.norm(x)
        y = np.cross(x, left - back)
        if np.linalg.norm(y) < 1e-9:
            raise RecordingError(source, "left lies on the front-back line", field="head_frame")
        y /= np.linalg.norm(y)
        return cls(matrix=np.vstack([x, y]), origin=front, source=source)

    def to_dict(self) -> dict:
        return {"matrix": self.matrix.tolist(), "origin_m": self.origin.tolist(),
                "source": self.source}

    @classmethod
    def from_dict(cls, d: dict, where: str) -> "HeadFrame":
        try:
            m = np.asarray(d["matrix"], float)
            o = np.asarray(d["origin_m"], float)
        except (KeyError, TypeError, ValueError) as exc:
            raise RecordingError(where, f"expected matrix and origin_m: {exc}",
                                 field="head_frame") from None
        if m.ndim != 2 or m.shape[0] != 2 or o.shape != (m.shape[1],):
            raise RecordingError(where, f"matrix must be (2, D) and origin_m (D,), got "
                                 f"{m.shape} and {o.shape}", field="head_frame")
        return cls(matrix=m, origin=o, source=str(d.get("source", "")))
