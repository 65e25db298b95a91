"""The simulator's inputs: validation of Lambda and Commands messages, the held input and the
queue of stamped commands (the node's docstring says what is accepted and when it applies).

:class:`Inputs` is shared by the executor's callbacks (which add inputs) and the simulation
loop (which takes the input of each chunk); every method that reads or changes the held
input runs under the lock it was given (a ``threading.Condition``, the loop's).
"""

import bisect
import struct
import time

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from vocaltract.control.commands import ALL_COMMANDS
from vocaltract.physics.model import LAMBDA_MAX_RATIO, LAMBDA_SATURATED_RATIO
from vocaltract_msgs.msg import Commands

#: Largest |command| accepted [SD].
MAX_COMMAND_SD = 6.0
#: frame_ids with which :class:`CommandsDecoder` checks its reading of the CDR layout
#: against rclpy's deserialisation at start (every alignment of the string's end).
DECODER_CHECK_FRAME_IDS = ('', 'a', 'ab', 'abc', 'abcd', 'abcde', 'abcdef', 'abcdefg',
                           'abcdefgh', 'vocaltract')
#: Input sources (``input_source``, diagnostics).
SOURCE_START, SOURCE_COMMANDS, SOURCE_LAMBDA = 'start_configuration', 'commands', 'lambda'


class Rejected(ValueError):
    """An input message is refused; the message says why."""


def outside_bounds(lam, names, rest_lengths, lambda_range):
    """Why ``lam`` (n_fibres,) m is outside ``lambda_range`` (``Model.lambda_range()``), or
    ''."""
    low, high = lambda_range
    outside = np.flatnonzero((lam < low) | (lam > high))
    if not outside.size:
        return ''
    i = outside[0]
    return (f'{names[i]} = {lam[i]:.6g} m is outside [{low[i]:.6g}, {high[i]:.6g}] m '
            f'({LAMBDA_SATURATED_RATIO:g} x its rest length {rest_lengths[i]:.6g} m minus its '
            f'saturating activation, {LAMBDA_MAX_RATIO:g} x its rest length)')


class CommandsDecoder:
    """The stamps and values of serialised vocaltract_msgs/Commands messages (the bytes of a
    raw subscription), many at a time.

    A Commands message is a std_msgs/Header (int32 sec, uint32 nanosec, string frame_id)
    then seven float64 in the order of ``ALL_COMMANDS``; in CDR (little- or big-endian,
    after a 4-byte encapsulation header) the floats start at the first multiple of 8 (counted
    from the end of the encapsulation) after the frame_id. Reading them with ``struct`` takes
    0.4 us a message, rclpy's ``deserialize_message`` 9 us (measured here): under a flood of
    20 kHz that is 1 % against 19 % of a core, under the interpreter lock that the
    simulation thread needs. At start the reading is checked against
    ``deserialize_message`` (:data:`DECODER_CHECK_FRAME_IDS`); if they ever differ (another
    middleware's encoding), every message is deserialised by rclpy instead.
    """

    def __init__(self):
        self.fast = True
        self.fast = all(self._agrees(frame_id, k) for k, frame_id in
                        enumerate(DECODER_CHECK_FRAME_IDS))

    def _agrees(self, frame_id, k):
        msg = Commands(**{name: 0.25 * (k + 1) + i for i, name in enumerate(ALL_COMMANDS)})
        msg.header.frame_id = frame_id
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1000 + k, 999_999_000 + k
        stamps, values, decoded = self.decode([serialize_message(msg)])
        expected = [getattr(msg, name) for name in ALL_COMMANDS]
        return bool(decoded[0] and
                    stamps[0] == (1000 + k) * 1_000_000_000 + 999_999_000 + k and
                    np.array_equal(values[0], expected))

    def decode(self, batch):
        """(stamps [ns] (n,) int64, values (n, 7) float, decoded (n,) bool) of the serialised
        messages of ``batch``; a message that cannot be decoded (too short, unreadable) has
        ``decoded`` False and NaN values."""
        n = len(batch)
        stamps = np.zeros(n, np.int64)
        values = np.full((n, len(ALL_COMMANDS)), np.nan)
        decoded = np.zeros(n, bool)
        for i, data in enumerate(batch):
            try:
                if self.fast and len(data) >= 16 and data[1] in (0, 1):
                    order = '<' if data[1] == 1 else '>'
                    sec, nanosec, length = struct.unpack_from(order + 'iII', data, 4)
                    at = 4 + ((12 + length + 7) & ~7)
                    values[i] = struct.unpack_from(order + '7d', data, at)
                else:
                    msg = deserialize_message(data, Commands)
                    sec, nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
                    values[i] = [getattr(msg, name) for name in ALL_COMMANDS]
                stamps[i] = sec * 1_000_000_000 + nanosec
                decoded[i] = True
            except (struct.error, RuntimeError, ValueError, OverflowError):
                values[i] = np.nan   # too short or unreadable: rejected
        return stamps, values, decoded


def commands_problem(a):
    """Why the amplitudes ``a`` (7,) of a Commands message are refused, or ''."""
    bad = [f'{name} = {value}' for name, value in zip(ALL_COMMANDS, a)
           if not np.isfinite(value)]
    if bad:
        return f'not finite: {", ".join(bad)}'
    bad = [f'{name} = {value:g}' for name, value in zip(ALL_COMMANDS[:-1], a[:-1])
           if abs(value) > MAX_COMMAND_SD]
    if bad:
        return f'{", ".join(bad)} SD outside [-{MAX_COMMAND_SD:g}, {MAX_COMMAND_SD:g}] SD'
    if not 0.0 <= a[-1] <= 1.0:
        return f'cocontraction = {a[-1]:g} outside [0, 1]'
    return ''


def commands_accepted(values):
    """Which rows of ``values`` (n, 7) are acceptable Commands amplitudes (n,) bool: every
    value finite, the six commands within +-MAX_COMMAND_SD, cocontraction in [0, 1] (the
    rule of :func:`commands_problem`, at numpy speed)."""
    values = np.asarray(values, float)
    return (np.isfinite(values).all(axis=1)
            & (np.abs(values[:, :-1]) <= MAX_COMMAND_SD).all(axis=1)
            & (values[:, -1] >= 0.0) & (values[:, -1] <= 1.0))


class Inputs:
    """Validated inputs held between messages (a zero-order hold) and the stamped-command
    queue.

    Parameters
    ----------
    model : vocaltract.physics.model.Model
    basis : vocaltract.control.commands.CommandBasis or None
        In the model's fibre order; None: raw lambda only.
    initial_lambda : ndarray, shape (n_fibres,)
        The input before the first message and after a reset (m).
    lock : threading.Condition
        Guards the held input (shared with the simulation loop).
    stamped : bool
        ``command_timing`` = ``stamp``: commands are queued and apply from their stamps.
    lambda_timeout_s : float
        Raw lambda overrides the commands until none has been accepted for this long [s,
        wall]; 0 = never.
    """

    def __init__(self, model, basis, initial_lambda, lock, stamped, lambda_timeout_s):
        self.names = list(model.fibre_names)
        self._index = {name: i for i, name in enumerate(self.names)}
        self._rest = model.rest_lengths()
        self.lambda_range = model.lambda_range()
        self.basis = basis
        self.initial_lambda = initial_lambda
        self.lock = lock
        self.stamped = stamped
        self.lambda_timeout_s = lambda_timeout_s
        self.commands_lambda = None     # lambda of the last accepted Commands message
        self.queue = []                 # command_timing stamp: [(stamp_ns, lambda)], sorted
        self.last_stamp_ns = None       # latest stamp received (command_timing stamp)
        self.raw_lambda = None          # last accepted Lambda message
        self.raw_wall = 0.0             # its arrival [s, time.monotonic]
        self.arrival = None             # arrival of the newest held input no chunk has taken

    # -- validation (no lock) -----------------------------------------------------------

    def outside_bounds(self, lam):
        """Why ``lam`` is outside the accepted lambda range, or ''."""
        return outside_bounds(lam, self.names, self._rest, self.lambda_range)

    def lambda_of(self, msg):
        """The lambda (n_fibres,) m of a Lambda message in the model's fibre order; raises
        :class:`Rejected`."""
        names, values = list(msg.fibre_names), np.asarray(msg.lambda_m, float)
        n = len(self.names)
        if len(values) != n or len(names) != n:
            raise Rejected(f'{len(names)} fibre names and {len(values)} values, expected {n} '
                           f'of each')
        index = [self._index.get(name, -1) for name in names]
        if -1 in index or len(set(index)) != n:
            unknown = [name for name, i in zip(names, index) if i < 0]
            raise Rejected(f'fibre names are not the model\'s fibres each once'
                           f'{": unknown " + ", ".join(unknown) if unknown else ""}')
        lam = np.empty(n)
        lam[index] = values
        if not np.all(np.isfinite(lam)):
            raise Rejected('a value is not finite')
        why = self.outside_bounds(lam)
        if why:
            raise Rejected(why)
        return lam

    def commands_lambdas(self, values):
        """The lambdas (..., n_fibres) m of accepted Commands amplitudes ``values`` (..., 7)
        through the basis, clipped into the accepted range (outside it a static fibre's
        force is the same as on its edge at every length from 0.5 to 2 rest lengths)."""
        return self.basis.to_lambda(values, self.lambda_range)

    # -- the held input (under the lock) ------------------------------------------------

    def hold_lambda(self, lam):
        """A raw lambda takes over (called under the lock)."""
        self.raw_lambda = lam
        self.raw_wall = self.arrival = time.monotonic()

    def hold_commands(self, lam, stamp_ns):
        """The lambda of a Commands message: held, or queued from ``stamp_ns`` with
        ``command_timing`` stamp (called under the lock; wakes a waiting loop)."""
        if self.stamped:
            bisect.insort(self.queue, (stamp_ns, lam), key=lambda item: item[0])
            self.last_stamp_ns = max(stamp_ns, self.last_stamp_ns or 0)
            self.lock.notify_all()
        else:
            self.commands_lambda = lam
            self.arrival = time.monotonic()

    def take_arrival(self):
        """When the newest held input not yet taken by a chunk arrived [s, time.monotonic],
        or None; the next chunk takes it (under the lock)."""
        arrival, self.arrival = self.arrival, None
        return arrival

    def select(self):
        """(lambda, source) for the next chunk (under the lock)."""
        raw, commands = self.raw_lambda, self.commands_lambda
        if raw is not None:
            timeout = self.lambda_timeout_s
            if commands is None or timeout <= 0.0 or \
                    time.monotonic() - self.raw_wall <= timeout:
                return raw, SOURCE_LAMBDA
        if commands is not None:
            return commands, SOURCE_COMMANDS
        return self.initial_lambda, SOURCE_START

    def forget(self):
        """Back to the start configuration's lambda (under the lock)."""
        self.commands_lambda = None
        self.queue.clear()
        self.last_stamp_ns = None
        self.raw_lambda = None
        self.arrival = None

    def commands_missing(self, last_start_ns):
        """Whether the chunk whose last step starts at ``last_start_ns`` still lacks its
        stamped commands: some have been received, none stamped that late (under the
        lock)."""
        return self.last_stamp_ns is not None and self.last_stamp_ns < last_start_ns

    def due(self, sim_ns, steps, dt_ns):
        """command_timing stamp (under the lock): take the queued commands due by the last
        step of the chunk that starts at ``sim_ns``; the one in force at its first step
        becomes the held commands. Returns the later changes ``[(step index, lambda)]`` and
        how many came after their stamp (late)."""
        changes, late = [], 0
        last_start = sim_ns + (steps - 1) * dt_ns
        while self.queue and self.queue[0][0] <= last_start:
            stamp_ns, lam = self.queue.pop(0)
            late += stamp_ns <= sim_ns - dt_ns
            j = max(0, -(-(stamp_ns - sim_ns) // dt_ns))      # first step starting >= stamp
            if j == 0:
                self.commands_lambda = lam
            else:
                changes.append((j, lam))
        return changes, late
