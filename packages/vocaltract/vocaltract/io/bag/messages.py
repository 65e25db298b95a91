"""The project's messages written from the core: a ``rosbags`` type store that knows
vocaltract_msgs (from the package's ``.msg`` definitions, :data:`vocaltract.paths.MSG_DIR`)
and the simulator's state messages of a static configuration.

:func:`state_messages` gives, for a configuration ``Q`` at rest (a fitted frame), the
``articulator_state`` and ``mesh_state`` messages with the fields the simulator node fills
(bony DOF in m/rad with zero rates, the MN/TT/TB/TD landmarks, every node's position with
zero velocity and the magnitude of its palate contact force, N), so that a bag of fitted frames reads like a
recorded run: ``vocaltract acoustics synth`` voices it and :func:`vocaltract.io.bag.read_bag`
reads it.
"""

from __future__ import annotations

import functools

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from vocaltract.paths import MSG_DIR
from vocaltract.physics.model import BONE_DOFS

#: The vocaltract_msgs types the store knows.
MESSAGES = ("ArticulatorState", "MeshState", "Lambda")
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
