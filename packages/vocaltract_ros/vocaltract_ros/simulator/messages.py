"""The simulator's messages: serialised state templates, RViz markers and diagnostics.

Everything here turns a model state into bytes or message objects; only
:class:`StatePublisher` also publishes them (rcl's C call, from compiled code).
"""

import array
import ctypes
import itertools
import struct

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Vector3
from numba import njit
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray
from vocaltract.errors import VocalTractError
from vocaltract.physics import kinematics, motion
from vocaltract.physics.model import BONE_DOFS
from vocaltract_msgs.msg import ArticulatorState, MeshState, MuscleState

#: Frame of every published state and marker (the model frame: x anterior, y superior).
FRAME_ID = 'vocaltract'
#: Array fields of MeshState and MuscleState, in the order StateMessages.values gives them.
MESH_ARRAYS = ('x', 'y', 'vx', 'vy', 'contact_force')
MUSCLE_ARRAYS = ('lambda_m', 'length', 'lengthening_rate', 'activation', 'force')
#: Marker line width [m] and sphere diameter [m].
LINE_WIDTH_M = 0.0005
SPHERE_DIAMETER_M = 0.004


class MessageLayoutError(VocalTractError):
    """A message's serialised layout is not the one the templates need."""


#: Marker values of the two serialisations of a template (the i-th stamp's bytes XOR i): the
#: serialiser leaves its padding bytes uninitialised, so a marker may also turn up in the
#: garbage of one serialisation (seen: a stamp marker twice, at startup, now and then); a
#: field is where both serialisations hold their own marker.
_STAMP_MARKERS = ((0x5A5A5A5A, 0x2B2B2B2B), (0x3C3C3C3C, 0x1D1D1D1D))
_DOUBLE_MARKERS = (1.0e200, 1.0e199)
_FLOAT_MARKERS = (1.0e30, 1.0e29)
#: C type of rcl's ``rcl_publish_serialized_message(const rcl_publisher_t *, const
#: rcl_serialized_message_t *, rmw_publisher_allocation_t *)`` (rcl/publisher.h), which
#: returns an rcl_ret_t (0 = RCL_RET_OK).
RCL_PUBLISH_SERIALIZED = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                                          ctypes.c_void_p)
#: 64-bit words of an rcl_serialized_message_t (rcutils_uint8_array_t: buffer, buffer_length,
#: buffer_capacity, then an rcutils_allocator_t of five pointers).
SERIALIZED_MESSAGE_WORDS = 8


class Serialised:
    """A message serialised once (CDR), whose stamps and float fields are then written
    straight into a copy of those bytes: publishing bytes skips rclpy's conversion of the
    Python message (its string arrays, its field checks, one object per point), about 3x
    cheaper for the state messages and 20x for the markers.

    The layout is found, not assumed: the message is serialised twice, each changing number
    set to a distinct marker value each time, and a field is at the one offset where both
    serialisations hold its marker (each array contiguous). Valid because every array has a
    fixed length and every string a fixed value for the node's lifetime.

    Parameters
    ----------
    msg : rclpy message
        With its constant fields set; a sequence of messages named in ``arrays`` already
        holds its (fixed) number of elements.
    stamps : list of str
        Dotted paths of its builtin_interfaces/Time fields (``header.stamp``, ``clock``,
        ``markers[2].header.stamp``); :meth:`fill` sets them all to one time.
    scalars : list of str
        Dotted paths of the float64 scalars that change.
    arrays : list of (str, int)
        Fields that change and their fixed lengths: a float64[] field (filled from
        ``(length,)`` values), or a sequence of messages whose fields are all float64 or
        all float32, such as geometry_msgs/Point or std_msgs/ColorRGBA (filled from
        ``(length, fields)`` values).
    """

    def __init__(self, msg, stamps, scalars=(), arrays=()):
        self.msg_type = type(msg)
        marked = [self._mark(msg, stamps, scalars, arrays, g) for g in (0, 1)]
        raws = [raw for raw, _ in marked]
        if any(raw[:2] != b'\x00\x01' for raw in raws) or len(raws[0]) != len(raws[1]):
            raise MessageLayoutError(f'{self.msg_type.__name__}: not little-endian CDR of a '
                                     f'fixed layout')

        def find(fields, what):
            """The one offset where serialisation g holds ``fields[g]`` (bytes)."""
            first, second = fields
            hits, at = [], raws[0].find(first)
            while at >= 0:
                if raws[1].startswith(second, at):
                    hits.append(at)
                at = raws[0].find(first, at + 1)
            if len(hits) != 1:
                raise MessageLayoutError(f'{self.msg_type.__name__}.{what}: not found once in '
                                         f'its serialised form')
            return hits[0]

        (stamps0, scalars0, layouts0), (stamps1, scalars1, layouts1) = \
            (plan for _, plan in marked)
        self._stamps = [
            (find((struct.pack('<i', a[0]), struct.pack('<i', b[0])), path + '.sec'),
             find((struct.pack('<I', a[1]), struct.pack('<I', b[1])), path + '.nanosec'))
            for path, a, b in zip(stamps, stamps0, stamps1)]
        self._scalars = [find((struct.pack('<d', a), struct.pack('<d', b)), path)
                         for path, a, b in zip(scalars, scalars0, scalars1)]
        self._arrays = []
        for (path, _), a, b in zip(arrays, layouts0, layouts1):
            at = find((a.tobytes(), b.tobytes()), path + ' (contiguous)')
            self._arrays.append((at, a.dtype.str, a.size, a.shape))
        self._template = bytes(raws[0])

    def _mark(self, msg, stamps, scalars, arrays, generation):
        """Set every changing number of ``msg`` to the marker values of serialisation
        ``generation`` (0 or 1); returns (its CDR bytes, (stamp markers, scalar markers,
        array markers))."""
        doubles = iter(_DOUBLE_MARKERS[generation] * (1.0 + 1e-6 * k)
                       for k in itertools.count(1))
        floats = iter(_FLOAT_MARKERS[generation] * (1.0 + 1e-5 * k) for k in itertools.count(1))
        scalar_values = []
        for path in scalars:
            obj, leaf = _field(msg, path)
            scalar_values.append(next(doubles))
            setattr(obj, leaf, scalar_values[-1])
        layouts = []
        for path, length in arrays:
            obj, leaf = _field(msg, path)
            elements = getattr(obj, leaf)
            if isinstance(elements, list):   # a sequence of messages
                types = set(type(elements[0]).get_fields_and_field_types().values())
                if len(elements) != length or types not in ({'double'}, {'float'}):
                    raise MessageLayoutError(f'{self.msg_type.__name__}.{path}: not '
                                             f'{length} messages of float64 or float32 fields')
                names = list(type(elements[0]).get_fields_and_field_types())
                dtype, source = ('<f8', doubles) if types == {'double'} else ('<f4', floats)
                values = [[next(source) for _ in names] for _ in elements]
                for element, row in zip(elements, values):
                    for name, value in zip(names, row):
                        setattr(element, name, value)
            else:
                dtype, values = '<f8', [next(doubles) for _ in range(length)]
                setattr(obj, leaf, array.array('d', values))
            layouts.append(np.array(values, dtype))
        sec0, nanosec0 = _STAMP_MARKERS[generation]
        stamp_values = [(sec0 ^ (i * 0x01010101), nanosec0 ^ (i * 0x01010101))
                        for i in range(len(stamps))]
        for path, (sec, nanosec) in zip(stamps, stamp_values):
            obj, leaf = _field(msg, path)
            time_msg = getattr(obj, leaf)
            time_msg.sec, time_msg.nanosec = sec, nanosec
        return serialize_message(msg), (stamp_values, scalar_values, layouts)

    def layout(self):
        """The byte offsets for :func:`_write_states`: stamps (S, 2) int64 (sec, nanosec),
        scalars (M,) int64, arrays (A,) int64; every array must be float64 and 1-D."""
        if any(dtype != '<f8' or len(shape) != 1 for _, dtype, _, shape in self._arrays):
            raise MessageLayoutError(f'{self.msg_type.__name__}: an array is not float64[]')
        return (np.array(self._stamps, np.int64).reshape(-1, 2),
                np.array(self._scalars, np.int64),
                np.array([at for at, _, _, _ in self._arrays], np.int64))

    def buffer(self):
        """A writable copy of the template's bytes (uint8 array)."""
        return np.frombuffer(bytearray(self._template), np.uint8)

    def fill(self, sec, nanosec, scalars=(), arrays=()):
        """The serialised message with this stamp and these values (template order)."""
        buf = bytearray(self._template)
        for at_sec, at_nanosec in self._stamps:
            struct.pack_into('<i', buf, at_sec, sec)
            struct.pack_into('<I', buf, at_nanosec, nanosec)
        for at, value in zip(self._scalars, scalars):
            struct.pack_into('<d', buf, at, value)
        for (at, dtype, count, shape), values in zip(self._arrays, arrays):
            np.frombuffer(buf, dtype, count, at).reshape(shape)[...] = values
        return bytes(buf)


def _field(msg, path):
    """(object, field name) of a dotted path such as ``markers[2].pose.position.x``."""
    *parents, leaf = path.split('.')
    obj = msg
    for name in parents:
        name, _, index = name.partition('[')
        obj = getattr(obj, name)
        if index:
            obj = obj[int(index.rstrip(']'))]
    return obj, leaf


def stamp(ns):
    """builtin_interfaces/Time of ``ns`` nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _colour(r, g, b, a=1.0):
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def mesh_edges(elements):
    """Unique node pairs (E, 2) of the element edges."""
    edges = set()
    for element in np.asarray(elements, int):
        for a, b in zip(element, np.roll(element, -1)):
            edges.add((min(a, b), max(a, b)))
    return np.array(sorted(edges), int)


class StateMessages:
    """/clock and the three state messages of a model state, as bytes (:class:`Serialised`
    templates: constant fields such as the frame, the mesh size and the fibre and muscle
    names are in the template; stamps and numbers are written into one buffer of its bytes
    per message, reused: call :meth:`serialise` from one thread at a time).

    Parameters
    ----------
    model : vocaltract.physics.model.Model
    state : vocaltract.physics.model.State
        Any state of the model (sets the articulator fields' order).
    """

    def __init__(self, model, state):
        self._model = model
        geometry = model.geometry
        self._landmark_nodes = [(name.lower(), node)
                                for name, node in geometry.landmark_nodes.items()]
        n_nodes, n_fibres = geometry.rows * geometry.cols, len(model.fibre_names)
        bones = list(model.bones(state))
        points = [f'{name}.{axis}' for name in ('mn', *[n for n, _ in self._landmark_nodes])
                  for axis in 'xy']
        self._clock = Serialised(ClockMsg(), ['clock'])
        self._states = (
            Serialised(ArticulatorState(header=Header(frame_id=FRAME_ID)), ['header.stamp'],
                       scalars=bones + points),
            Serialised(MeshState(header=Header(frame_id=FRAME_ID), rows=geometry.rows,
                                 cols=geometry.cols), ['header.stamp'],
                       arrays=[(name, n_nodes) for name in MESH_ARRAYS]),
            Serialised(MuscleState(header=Header(frame_id=FRAME_ID),
                                   fibre_names=list(model.fibre_names),
                                   muscle_names=list(model.fibre_muscles)), ['header.stamp'],
                       arrays=[(name, n_fibres) for name in MUSCLE_ARRAYS]))
        # the compiled writer: each bone scalar is an entry of y (Model.bones' order)
        k, n = model.kernel, model.ndof
        source = {name: k.ij + i for i, name in enumerate(BONE_DOFS)}
        source.update({name + '_rate': n + k.ij + i for i, name in enumerate(BONE_DOFS)})
        if set(bones) != set(source):
            raise MessageLayoutError(f'ArticulatorState: bone fields {bones}, expected '
                                     f'{list(source)}')
        self._bone_y = np.array([source[name] for name in bones], np.int64)
        self._landmarks = np.array([node for _, node in self._landmark_nodes], np.int64)
        self._jaw_mn = np.asarray(geometry.jaw_mn, float) - k.c0
        self._buffers = [t.buffer() for t in (self._clock, *self._states)]
        (clock_stamps, _, _), (art_stamps, art_scalars, _), (mesh_stamps, _, mesh_arrays), \
            (muscle_stamps, _, muscle_arrays) = [t.layout() for t in (self._clock, *self._states)]
        clock, art, mesh, muscles = self._buffers
        #: _write_states' arguments after the stamp: each buffer with its offsets
        self._buffer_layouts = (clock, clock_stamps, art, art_stamps, art_scalars, mesh,
                                mesh_stamps, mesh_arrays, muscles, muscle_stamps, muscle_arrays)

    def writer_arguments(self, state, lam, sim_ns):
        """The arguments of :func:`_write_states` that write ``state`` at ``sim_ns`` [ns] into
        :attr:`buffers` (lambda ``lam`` [m])."""
        model = self._model
        sec, nanosec = divmod(sim_ns, 1_000_000_000)
        l_del, ld_del = model.delayed_kinematics(state)
        return (model.kernel, state.y, model.ndof, l_del, ld_del, np.asarray(lam, float),
                model.delay_steps > 0, self._jaw_mn, self._bone_y, self._landmarks, sec,
                nanosec, *self._buffer_layouts)

    def batch_arguments(self, states, lams, sim_ns):
        """The arguments of :func:`_write_and_publish` after the publishers: the ``states``
        as rows, with their lambdas ``lams`` [m] and stamps ``sim_ns`` [ns]."""
        model = self._model
        delayed = [model.delayed_kinematics(state) for state in states]
        secs, nanosecs = np.divmod(np.array(sim_ns, np.int64), 1_000_000_000)
        return (model.kernel, _rows([state.y for state in states]), model.ndof,
                _rows([d[0] for d in delayed]), _rows([d[1] for d in delayed]),
                _rows([np.asarray(lam, float) for lam in lams]), model.delay_steps > 0,
                self._jaw_mn, self._bone_y, self._landmarks, secs, nanosecs,
                *self._buffer_layouts)

    @property
    def buffers(self):
        """The buffers (uint8 arrays) of /clock, ArticulatorState, MeshState and MuscleState
        that :func:`_write_states` fills (reused: one writer at a time)."""
        return self._buffers

    def serialise(self, state, lam, sim_ns):
        """(/clock, ArticulatorState, MeshState, MuscleState) of ``state`` at ``sim_ns`` as
        CDR bytes, ready to publish, written into the templates by one compiled call that
        releases the interpreter lock (:func:`_write_states`; through
        :meth:`Serialised.fill` the publisher thread held it for 163 us per state)."""
        _write_states(*self.writer_arguments(state, lam, sim_ns))
        clock, art, mesh, muscles = self._buffers
        return clock.tobytes(), art.tobytes(), mesh.tobytes(), muscles.tobytes()

    def decoded(self, state, lam, sim_ns):
        """(ArticulatorState, MeshState, MuscleState) message objects, decoded from the
        bytes that would be published."""
        _, *raw = self.serialise(state, lam, sim_ns)
        return tuple(deserialize_message(r, t.msg_type) for r, t in zip(raw, self._states))


@njit(cache=True)
def _put(buf, at, values):
    """Write the float64 ``values`` (1-D) into ``buf`` (uint8) from byte ``at`` (the
    little-endian CDR of this machine's doubles)."""
    raw = np.ascontiguousarray(values).view(np.uint8)
    buf[at:at + raw.size] = raw


@njit(cache=True)
def _put_stamps(buf, stamps, sec, nanosec):
    """Write the builtin_interfaces/Time ``sec`` (int32) and ``nanosec`` (uint32) at each
    of ``stamps`` (S, 2)."""
    raw_sec = np.array([sec], np.int32).view(np.uint8)
    raw_nanosec = np.array([nanosec], np.uint32).view(np.uint8)
    for i in range(stamps.shape[0]):
        buf[stamps[i, 0]:stamps[i, 0] + 4] = raw_sec
        buf[stamps[i, 1]:stamps[i, 1] + 4] = raw_nanosec


@njit(cache=True, nogil=True)
def _write_states(kern, y, n, l_del, ld_del, lam, use_delay, jaw_mn, bone_y, landmarks, sec,
                  nanosec, clock, clock_stamps, art, art_stamps, art_scalars, mesh, mesh_stamps,
                  mesh_arrays, muscles, muscle_stamps, muscle_arrays):
    """Write the state ``y`` into the templates' buffers at the offsets of
    :meth:`Serialised.layout`, with the stamp ``sec``, ``nanosec``: ArticulatorState's
    scalars are the bones' entries ``bone_y`` of ``y``, then MN and the ``landmarks``
    nodes (x, y); MeshState's arrays (MESH_ARRAYS) the nodes' positions, velocities and
    contact force magnitudes, MuscleState's (MUSCLE_ARRAYS) lambda and the fibres' lengths,
    rates, activations and forces (:func:`vocaltract.physics.motion.observables`)."""
    x, v, fc, mn, length, rate, act, tension = motion.observables(
        kern, y[:n], y[n:2 * n], y[2 * n:2 * n + kern.n_fibres], l_del, ld_del, lam,
        use_delay, jaw_mn)
    _put_stamps(clock, clock_stamps, sec, nanosec)
    _put_stamps(art, art_stamps, sec, nanosec)
    _put_stamps(mesh, mesh_stamps, sec, nanosec)
    _put_stamps(muscles, muscle_stamps, sec, nanosec)
    scalars = np.empty(bone_y.size + 2 + 2 * landmarks.size)
    for i in range(bone_y.size):
        scalars[i] = y[bone_y[i]]
    scalars[bone_y.size], scalars[bone_y.size + 1] = mn[0], mn[1]
    for j in range(landmarks.size):
        scalars[bone_y.size + 2 + 2 * j] = x[landmarks[j], 0]
        scalars[bone_y.size + 3 + 2 * j] = x[landmarks[j], 1]
    for i in range(art_scalars.size):
        _put(art, art_scalars[i], scalars[i:i + 1])
    _put(mesh, mesh_arrays[0], x[:, 0])
    _put(mesh, mesh_arrays[1], x[:, 1])
    _put(mesh, mesh_arrays[2], v[:, 0])
    _put(mesh, mesh_arrays[3], v[:, 1])
    _put(mesh, mesh_arrays[4], np.hypot(fc[:, 0], fc[:, 1]))
    _put(muscles, muscle_arrays[0], lam)
    _put(muscles, muscle_arrays[1], length)
    _put(muscles, muscle_arrays[2], rate)
    _put(muscles, muscle_arrays[3], act)
    _put(muscles, muscle_arrays[4], tension)


@njit(cache=True, nogil=True)
def _write_and_publish(publish, publishers, messages, kern, ys, n, l_dels, ld_dels, lams,
                       use_delay, jaw_mn, bone_y, landmarks, secs, nanosecs, clock,
                       clock_stamps, art, art_stamps, art_scalars, mesh, mesh_stamps,
                       mesh_arrays, muscles, muscle_stamps, muscle_arrays):
    """For each state b of a batch (rows of ``ys``, ``l_dels``, ``ld_dels``, ``lams``, stamp
    ``secs[b]``, ``nanosecs[b]``), in order: :func:`_write_states`, then
    ``publish(publishers[i], messages[i], NULL)`` for each message in order (``publish``:
    rcl_publish_serialized_message, :data:`RCL_PUBLISH_SERIALIZED`; ``publishers`` the
    rcl_publisher_t addresses, ``messages`` those of the rcl_serialized_message_t that
    describe the buffers), all without the interpreter lock. Returns (states published,
    index + 1 of the message that failed or 0, its rcl_ret_t or 0)."""
    for b in range(ys.shape[0]):
        _write_states(kern, ys[b], n, l_dels[b], ld_dels[b], lams[b], use_delay, jaw_mn,
                      bone_y, landmarks, secs[b], nanosecs[b], clock, clock_stamps, art,
                      art_stamps, art_scalars, mesh, mesh_stamps, mesh_arrays, muscles,
                      muscle_stamps, muscle_arrays)
        for i in range(publishers.size):
            status = publish(publishers[i], messages[i], 0)
            if status != 0:
                return b, i + 1, status
    return ys.shape[0], 0, 0


def _rows(arrays):
    """The 1-D ``arrays`` as the rows of one (len, size) array (a view for one)."""
    return arrays[0][None, :] if len(arrays) == 1 else np.stack(arrays)


def rcl_publish_serialized():
    """rcl's ``rcl_publish_serialized_message`` as a :data:`RCL_PUBLISH_SERIALIZED` function
    (from the librcl that rclpy has loaded), and rcutils' ``rcutils_reset_error``."""
    rcl = ctypes.CDLL('librcl.so')
    rcutils = ctypes.CDLL('librcutils.so')
    address = ctypes.cast(rcl.rcl_publish_serialized_message, ctypes.c_void_p).value
    reset = rcutils.rcutils_reset_error
    reset.argtypes, reset.restype = (), None
    return RCL_PUBLISH_SERIALIZED(address), reset


class StatePublisher:
    """Publishes /clock and the three state messages of each state of a batch:
    :class:`StateMessages` fills its buffers and rcl publishes them, state after state, in one
    compiled call that releases the interpreter lock (:func:`_write_and_publish`). rclpy's
    ``Publisher.publish`` holds the lock for the whole of each publish (3 us per message
    without a subscriber, 8-9 us with one) and the writer's call for its dispatch again; here
    the publisher thread holds it only for one dispatch per batch, so the loop thread, back
    from its integration, rarely waits for it (a wait costs a thread wake-up: about 30 us on
    these virtual machines).

    The rcl publishers stay in use (their rclpy handles entered) until :meth:`close`, so
    that a destroy waits for it, as around each of rclpy's publishes.

    Parameters
    ----------
    messages : StateMessages
    publishers : sequence of rclpy.publisher.Publisher
        Of /clock, ArticulatorState, MeshState and MuscleState, in that order.
    """

    def __init__(self, messages, publishers):
        self._messages = messages
        self._publish, self._reset_error = rcl_publish_serialized()
        self._handles = []
        for publisher in publishers:
            handle = publisher.handle
            handle.__enter__()
            self._handles.append(handle)
        self._names = [publisher.topic_name for publisher in publishers]
        self._pointers = np.array([h.pointer for h in self._handles], np.uint64)
        buffers = messages.buffers
        if len(buffers) != len(self._handles):
            self.close()
            raise MessageLayoutError(f'{len(self._handles)} publishers for {len(buffers)} '
                                     f'state messages')
        self._serialized = np.zeros((len(buffers), SERIALIZED_MESSAGE_WORDS), np.uint64)
        for row, buf in zip(self._serialized, buffers):
            row[:3] = (buf.ctypes.data, buf.size, buf.size)
        self._addresses = np.array([row.ctypes.data for row in self._serialized], np.uint64)

    @staticmethod
    def warm_up(messages, state, lam):
        """Compile (or load from numba's cache) the compiled call: it fills ``messages``'
        buffers with ``state`` and publishes nothing."""
        none = np.zeros(0, np.uint64)
        _write_and_publish(rcl_publish_serialized()[0], none, none,
                           *messages.batch_arguments([state], [lam], [0]))

    def publish(self, states, lams, sim_ns):
        """Publish the four messages of each of ``states`` (lambda ``lams[b]`` [m], stamp
        ``sim_ns[b]`` [ns]), state after state and each in order, in one compiled call;
        raises RuntimeError if rcl refuses one (e.g. after shutdown)."""
        if not self._handles:
            raise RuntimeError('StatePublisher: publish after close()')
        done, failed, status = _write_and_publish(
            self._publish, self._pointers, self._addresses,
            *self._messages.batch_arguments(states, lams, sim_ns))
        if failed:
            self._reset_error()
            raise RuntimeError(f'rcl_publish_serialized_message on {self._names[failed - 1]} '
                               f'returned {status} (state {done + 1} of {len(states)})')

    def close(self):
        """Release the rcl publishers (their handles); safe to call twice."""
        while self._handles:
            self._handles.pop().__exit__(None, None, None)


class MarkerBuilder:
    """MarkerArray of a state, serialised (a :class:`Serialised` template): tongue mesh,
    palate, jaw/hyoid/larynx spheres, fibres coloured by force (blue slack .. red at f_max),
    frame :data:`FRAME_ID`.

    Parameters
    ----------
    model : vocaltract.physics.model.Model
    """

    #: Namespaces of the markers, in the array's order.
    NAMESPACES = ('tongue', 'palate', 'jaw', 'hyoid', 'larynx', 'fibres')

    def __init__(self, model):
        self._model = model
        self._edges = mesh_edges(model.geometry.elements).ravel()
        self._fmax = np.asarray(model.geometry.fibre_f_max, float)
        ptr = np.asarray(model.kernel.fib_ptr)
        #: Each fibre segment's two points (2 S,) into the fibres' points, and its fibre.
        self._segments = np.array([j for i in range(len(ptr) - 1)
                                   for a in range(ptr[i], ptr[i + 1] - 1) for j in (a, a + 1)],
                                  int)
        self._segment_fibre = np.searchsorted(ptr, self._segments, side='right') - 1

        def marker(ns, kind, points=0, colours=0, colour=(1.0, 1.0, 1.0)):
            m = Marker(header=Header(frame_id=FRAME_ID), ns=ns, id=0, type=kind,
                       action=Marker.ADD, points=[Point() for _ in range(points)],
                       colors=[ColorRGBA() for _ in range(colours)], color=_colour(*colour))
            m.pose.orientation.w = 1.0
            m.scale = Vector3(x=LINE_WIDTH_M)
            return m

        tongue = marker('tongue', Marker.LINE_LIST, self._edges.size, colour=(0.9, 0.4, 0.4))
        palate = marker('palate', Marker.LINE_STRIP, colour=(0.8, 0.8, 0.8))
        palate.points = [Point(x=float(p[0]), y=float(p[1])) for p in model.geometry.palate]
        spheres = [marker(ns, Marker.SPHERE, colour=(0.9, 0.9, 0.6))
                   for ns in self.NAMESPACES[2:5]]
        for sphere in spheres:
            sphere.scale = Vector3(x=SPHERE_DIAMETER_M, y=SPHERE_DIAMETER_M,
                                   z=SPHERE_DIAMETER_M)
        n = self._segments.size
        fibres = marker('fibres', Marker.LINE_LIST, n, n)
        self._template = Serialised(
            MarkerArray(markers=[tongue, palate, *spheres, fibres]),
            [f'markers[{i}].header.stamp' for i in range(len(self.NAMESPACES))],
            scalars=[f'markers[{i}].pose.position.{axis}' for i in (2, 3, 4) for axis in 'xy'],
            arrays=[('markers[0].points', self._edges.size), ('markers[5].points', n),
                    ('markers[5].colors', n)])

    def __call__(self, state, lam, sim_ns):
        """The serialised MarkerArray (bytes) of ``state`` at ``sim_ns``."""
        model = self._model
        bones = model.bones(state)
        out = model.observables(state, lam)
        centres = (out['MN'], (bones['hyoid_x'], bones['hyoid_y']),
                   (model.geometry.larynx[0], bones['larynx_height']))
        level = np.clip(out['force'] / self._fmax, 0.0, 1.0)[self._segment_fibre]
        n = model.ndof
        points = kinematics.fibre_points(model.kernel, state.y[:n], state.y[n:2 * n])[0]

        def xyz(xy):
            return np.column_stack((xy, np.zeros(len(xy))))

        colours = np.column_stack((level, np.full(level.size, 0.2), 1.0 - level,
                                   np.ones(level.size)))
        sec, nanosec = divmod(sim_ns, 1_000_000_000)
        return self._template.fill(
            sec, nanosec, [float(c) for centre in centres for c in centre[:2]],
            [xyz(out['nodes'][self._edges]), xyz(points[self._segments]),
             colours])


def diagnostic_status(name, values, paused, rtf, achieved, basis_missing, divergences):
    """The DiagnosticStatus of the simulation: OK, or WARN when slower than 90 % of the
    real-time factor or after a divergence; ``values`` (dict of str) as key-values."""
    level, message = DiagnosticStatus.OK, 'running'
    if paused:
        message = 'paused'
    elif rtf > 0.0 and achieved < 0.9 * rtf:
        level, message = DiagnosticStatus.WARN, 'slower than the real_time_factor'
    if basis_missing:
        message += '; commands unavailable (no command basis)'
    if divergences:
        level = DiagnosticStatus.WARN
        message += f'; {divergences} divergence(s) since start'
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=FRAME_ID,
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])
