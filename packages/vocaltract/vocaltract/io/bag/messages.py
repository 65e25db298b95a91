"""The project's messages written from the core: a ``rosbags`` type store that knows
vocaltract_msgs (from the package's ``.msg`` definitions, :data:`vocaltract.paths.MSG_DIR`)
and the simulator's state messages of a static configuration.

:func:`state_messages` gives, for a configuration ``Q`` at rest (a fitted frame), the
``articulator_state`` and ``mesh_state`` messages with the fields the simulator node fills
(bony DOF in m/rad with zero rates, the MN/TT/TB/TD landmarks, every node's position with
zero velocity and the magnitude of its palate contact force, N), so that a bag of fitted
frames reads like a recorded run: ``vocaltract acoustics synth`` voices it and
:func:`vocaltract.io.bag.read_bag` reads it. :func:`observed_frame_message` gives a frame
of observed points as the fitter's live input, :func:`write_bag` writes such messages into a
bag, and :func:`bag_times` puts a session's trials on one time line.
"""

from __future__ import annotations

import functools

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from vocaltract.paths import MSG_DIR
from vocaltract.physics.model import BONE_DOFS

#: The vocaltract_msgs types the store knows.
MESSAGES = ("ArticulatorState", "MeshState", "Lambda", "ObservedFrame")
#: The vocaltract_msgs type of each topic of :func:`state_messages`.
STATE_TYPES = {"articulator_state": "ArticulatorState", "mesh_state": "MeshState"}
#: Landmark fields of ArticulatorState.
LANDMARK_FIELDS = ("mn", "tt", "tb", "td")


@functools.lru_cache(maxsize=1)
def typestore():
    """The ROS 2 Jazzy type store with :data:`MESSAGES` registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in MESSAGES:
        types.update(get_types_from_msg((MSG_DIR / f"{name}.msg").read_text(),
                                        f"vocaltract_msgs/msg/{name}"))
    store.register(types)
    return store


def msgtype(name: str) -> str:
    """``vocaltract_msgs/msg/<name>``."""
    return f"vocaltract_msgs/msg/{name}"


def header(t: float, frame_id: str = "vocaltract"):
    """A std_msgs/Header stamped ``t`` (s)."""
    T = typestore().types
    ns = int(round(t * 1e9))
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
        frame_id=frame_id)


def state_messages(model, q: np.ndarray, t: float) -> dict:
    """``{"articulator_state": msg, "mesh_state": msg}`` of configuration ``q`` (ndof,) at
    rest, stamped ``t`` (s)."""
    T = typestore().types
    k = model.kernel
    state = model.state_from(q)
    bones = {n: float(q[k.ij + i]) for i, n in enumerate(BONE_DOFS)}
    lm = model.landmarks_q(q)
    point = T["geometry_msgs/msg/Point"]
    art = T[msgtype("ArticulatorState")](
        header=header(t), **bones, **{f"{n}_rate": 0.0 for n in BONE_DOFS},
        **{f: point(x=float(lm[f.upper()][0]), y=float(lm[f.upper()][1]), z=0.0)
           for f in LANDMARK_FIELDS})
    x = model.node_positions_q(q)
    g = model.geometry
    mesh = T[msgtype("MeshState")](
        header=header(t), rows=int(g.rows), cols=int(g.cols),
        x=np.ascontiguousarray(x[:, 0]), y=np.ascontiguousarray(x[:, 1]),
        vx=np.zeros(len(x)), vy=np.zeros(len(x)),
        contact_force=np.linalg.norm(model.contact_forces(state), axis=1))
    return {"articulator_state": art, "mesh_state": mesh}


def lambda_message(fibre_names, lam: np.ndarray, t: float):
    """vocaltract_msgs/Lambda of ``lam`` (36,) m stamped ``t`` (s)."""
    return typestore().types[msgtype("Lambda")](
        header=header(t), fibre_names=list(fibre_names),
        lambda_m=np.asarray(lam, float))


def observed_frame_message(frame: dict, t: float):
    """vocaltract_msgs/ObservedFrame of a frame of ``vocaltract import`` (``points``: name
    -> [x, y] m, ``incisor``: [x, y] or None, ``larynx_height``: y or None), stamped ``t``."""
    T = typestore().types
    names = list(frame["points"])
    xy = np.array([frame["points"][n] for n in names], float).reshape(-1, 2)
    inc, lar = frame.get("incisor"), frame.get("larynx_height")
    return T[msgtype("ObservedFrame")](
        header=header(t), contour_x=np.zeros(0), contour_y=np.zeros(0), point_names=names,
        point_x=np.ascontiguousarray(xy[:, 0]), point_y=np.ascontiguousarray(xy[:, 1]),
        mn_observed=inc is not None,
        mn=T["geometry_msgs/msg/Point"](x=float((inc or [0, 0])[0]),
                                        y=float((inc or [0, 0])[1]), z=0.0),
        jaw_observed=False, jaw_x0=0.0, jaw_rotation=0.0, hyoid_observed=False, hyoid_x=0.0,
        hyoid_y=0.0, hyoid_angle=0.0, larynx_observed=lar is not None,
        larynx_height=float(lar if lar is not None else 0.0), cost="")


def write_bag(path, messages) -> None:
    """A new bag at ``path`` (replaced if it is one) of ``messages``: ``(t, topic, name,
    msg)`` with ``name`` a vocaltract_msgs type of :data:`MESSAGES`, each logged at its
    time ``t`` (s)."""
    from vocaltract.io.bag import BagWriter, qos_dict

    store = typestore()
    with BagWriter(path, overwrite=True) as writer:
        channels = {}
        for t, topic, name, msg in messages:
            if topic not in channels:
                channels[topic] = writer.add_topic(
                    topic, msgtype(name), store.generate_msgdef(msgtype(name))[0],
                    [qos_dict()])
            writer.write(channels[topic], int(round(t * 1e9)),
                         store.serialize_cdr(msg, msgtype(name)))


def bag_times(time_s: np.ndarray, trial: np.ndarray) -> np.ndarray:
    """One time line for a bag of several trials (s): each trial's times after the previous
    trial's end plus one median frame period, the first trial's as recorded."""
    time_s = np.asarray(time_s, float)
    out = time_s.copy()
    steps = np.diff(out)
    period = float(np.median(steps[steps > 0])) if np.any(steps > 0) else 0.01
    for t in np.unique(trial)[1:]:
        sel, before = trial == t, trial < t
        out[sel] = time_s[sel] + out[before].max() + period - time_s[sel].min()
    return out
