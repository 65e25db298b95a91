"""The simulator's inputs: validation of Lambda and Commands messages, the held input and the
queue of stamped commands (the node's docstring says what is accepted and when it applies).

:class:`Inputs` is shared by the executor's callbacks (which add inputs) and the simulation
loop (which takes the input of each chunk); every method that reads or changes the held
input runs under the lock it was given (a ``threading.Condition``, the loop's).
"""

import bisect
import time

import numpy as np
from vocaltract.control.commands import ALL_COMMANDS
from vocaltract.physics.model import LAMBDA_MAX_RATIO, LAMBDA_SATURATED_RATIO

#: Largest |command| accepted [SD].
MAX_COMMAND_SD = 6.0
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

    def commands_lambda_of(self, msg, basis_problem=''):
        """The lambda of a Commands message through the basis (clipped into the accepted
        range: outside it a static fibre's force is the same as on its edge at every length
        from 0.5 to 2 rest lengths); raises :class:`Rejected`."""
        if self.basis is None:
            raise Rejected(f'no command basis: {basis_problem}')
        a = np.array([getattr(msg, name) for name in ALL_COMMANDS], float)
        bad = [f'{name} = {value}' for name, value in zip(ALL_COMMANDS, a)
               if not np.isfinite(value)]
        if bad:
            raise Rejected(f'not finite: {", ".join(bad)}')
        bad = [f'{name} = {value:g}' for name, value in zip(ALL_COMMANDS[:-1], a[:-1])
               if abs(value) > MAX_COMMAND_SD]
        if bad:
            raise Rejected(f'{", ".join(bad)} SD outside [-{MAX_COMMAND_SD:g}, '
                           f'{MAX_COMMAND_SD:g}] SD')
        if not 0.0 <= a[-1] <= 1.0:
            raise Rejected(f'cocontraction = {a[-1]:g} outside [0, 1]')
        return self.basis.to_lambda(a, self.lambda_range)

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
