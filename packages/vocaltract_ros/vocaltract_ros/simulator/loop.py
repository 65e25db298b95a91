"""The simulation loop: a thread that advances the model chunk by chunk, paces it and hands
each state to a publisher thread (the node's docstring describes the timing).

:class:`SimulationLoop` owns the model's state, the simulation time, pause, reset and the
counters; the executor's callbacks reach them through its methods, under one lock (a
``threading.Condition`` shared with :class:`~vocaltract_ros.simulator.inputs.Inputs`).

Stepping and publishing are decoupled by a bounded FIFO queue: the integration
(``integrate.run``) releases the GIL, so while the loop thread integrates the next chunk the
publisher thread serialises and publishes the last one on the other core, instead of the two
taking turns. Every state is published, in order: when the publisher falls
:data:`PUBLISH_QUEUE_CHUNKS` behind, the loop waits for it (``publish_wait_s``), and a stop
publishes what is queued before it returns. The publisher takes every state queued at once
and publishes them in one compiled call that releases the GIL
(:class:`~vocaltract_ros.simulator.messages.StatePublisher`): it holds the GIL only around that
call, so the loop thread, back from its integration, seldom has to wait for it (a wait for the
GIL, like any wake-up of a sleeping thread, takes about 30 us on these virtual machines), and
a publisher that fell behind catches up with one wake-up instead of one per state.
"""

import collections
import threading
import time

import numpy as np
from vocaltract.errors import DivergenceError
from vocaltract_ros.simulator.inputs import SOURCE_COMMANDS, SOURCE_LAMBDA, SOURCE_START

#: Pacing: a chunk later than this behind its due time re-anchors the clock instead of
#: catching up [s of wall time].
MAX_LAG_S = 0.25
#: Paced, a chunk's input is read this long before the chunk is due [s of wall time]:
#: the LEAD_PERCENTILE of the last LEAD_WINDOW chunks' compute times plus LEAD_MARGIN_S
#: (the sleep's wake-up), at most one period (which it is until LEAD_WINDOW_MIN chunks
#: have been timed). Reading the input late instead of right after the previous publish
#: shortens the input's latency from 1-2 publish periods to 0-1 period plus the lead. Paced
#: bringup (bench_pipeline): 1.5 x the 95th percentile + 1 ms gave a lead of 2.5-2.8 ms and
#: chunks ready 2.0 ms early at the median; this rule 2.2-2.6 ms, chunks ready 1.2-1.5 ms
#: early at the median and lateness p99 0.4-1.1 ms.
LEAD_PERCENTILE = 99
LEAD_MARGIN_S = 0.0005
LEAD_WINDOW = 200
LEAD_WINDOW_MIN = 20
#: Paced chunks whose lateness is kept (``lateness_s``), inputs whose delay is kept
#: (``input_delays_s``).
LATENESS_HISTORY = 100_000
#: Longest wait of a reset request for the loop to take it [s].
RESET_TIMEOUT_S = 5.0
#: States the publisher thread may have queued before the loop waits for it [chunks].
PUBLISH_QUEUE_CHUNKS = 64
#: Free run (real_time_factor 0): the loop wakes the publisher thread once this many states
#: are queued, not for each one (waking a sleeping thread cost the loop thread 16 us, 30 us
#: on average, on these virtual machines: a third of a 1-step chunk); the publisher also
#: wakes by itself after FREE_RUN_FLUSH_S [s of wall time], so that no state waits longer.
FREE_RUN_WAKE_CHUNKS = 16
FREE_RUN_FLUSH_S = 0.002
#: How often a wait on the publisher thread checks that it is still alive [s].
PUBLISHER_POLL_S = 0.5
#: The loop's counters, all zero at start (``publish_s``: the publisher thread's time;
#: ``publish_wait_s``: the loop's waits for a full queue).
COUNTERS = ('steps', 'compute_s', 'max_step_s', 'publish_s', 'publish_wait_s', 'publishes',
            'paced_chunks',
            'deadline_misses', 'divergences', 'markers', 'lambda_rejected', 'lambda_accepted',
            'commands_rejected', 'commands_accepted', 'commands_late', 'command_wait_timeouts')


class History:
    """The last ``size`` values appended (floats), in a preallocated ring: :meth:`values`
    copies them at numpy speed (an array made from a full 100,000-entry deque took 6.4 ms,
    under the interpreter lock, at every diagnostics report; this copy 0.06 ms)."""

    def __init__(self, size):
        self._ring = np.empty(size)
        self._count = 0

    def append(self, value):
        self._ring[self._count % self._ring.size] = value
        self._count += 1

    def values(self):
        """A copy of the kept values, oldest first."""
        size = self._ring.size
        if self._count <= size:
            return self._ring[:self._count].copy()
        start = self._count % size
        return np.concatenate((self._ring[start:], self._ring[:start]))


class SimulationLoop:
    """Advances ``model`` in chunks of ``steps`` steps in its own thread.

    Parameters
    ----------
    model : vocaltract.physics.model.Model
    inputs : vocaltract_ros.simulator.inputs.Inputs
        Where each chunk's lambda comes from; its ``lock`` is the loop's lock.
    steps : int
        Steps per chunk (one publish period).
    publishes_per_marker : int
        Chunks per marker publication.
    start_state : vocaltract.physics.model.State
        State at start and after a reset.
    publish : callable
        ``publish(items)``, called by the publisher thread with a list of the (state, lam,
        sim_ns, markers) of one or more chunks (and of a start or a reset), oldest first:
        every state queued since its last call.
    logger : rclpy logger
    real_time_factor : float
        0 = as fast as possible; :attr:`real_time_factor` may be changed while running.
    command_wait_s : float
        With stamped commands: longest wait for a chunk's commands [s, wall]; 0 = never.
    paused : bool
        Wait for :meth:`resume` before the first state.
    describe_divergence : callable
        ``describe(state, lam, sim_ns)`` -> str: the last good state, for the log.
    is_alive : callable
        False when the process is shutting down (an exception then ends the loop quietly).
    """

    def __init__(self, model, inputs, steps, publishes_per_marker, start_state, publish,
                 logger, real_time_factor, command_wait_s, paused, describe_divergence,
                 is_alive):
        self._model, self._inputs = model, inputs
        self._steps, self._per_marker = steps, publishes_per_marker
        self.start_state = start_state
        self._publish = publish
        self._log = logger
        self.real_time_factor = real_time_factor
        self._command_wait_s = command_wait_s
        self._describe = describe_divergence
        self._is_alive = is_alive
        self.lock = inputs.lock
        self._paused = paused
        self._stop = False
        self._reset_requested = self._resets_done = 0
        self._reset_target = None       # State for a reset to a given state, None = start
        self._sim_ns = 0
        self._source = SOURCE_START
        self._stats = dict.fromkeys(COUNTERS, 0)
        self._lateness = History(LATENESS_HISTORY)
        self._input_delays = History(LATENESS_HISTORY)
        self._computes = collections.deque(maxlen=LEAD_WINDOW)
        self._lead_s = None   # None: one period
        self._timed = 0
        self._thread = threading.Thread(target=self._run, name='simulator_loop', daemon=True)
        self._outbox = collections.deque()   # (state, lam, sim_ns, markers, arrival)
        self._outbox_changed = threading.Condition(threading.Lock())
        self._publisher_idle = False   # waiting for states (under _outbox_changed)
        self._publisher_stop = False
        self._queued = self._published_count = 0
        self._publisher_done = threading.Condition(self.lock)
        self._publisher = threading.Thread(target=self._run_publisher,
                                           name='simulator_publisher', daemon=True)

    # -- control (any thread) -----------------------------------------------------------

    def start(self):
        self._publisher.start()
        self._thread.start()

    def stop(self):
        """Stop the loop (joins the thread), then the publisher thread once it has published
        every queued state; safe to call twice."""
        with self.lock:
            self._stop = True
            self.lock.notify_all()
        if self._thread.is_alive():
            self._thread.join()
        with self._outbox_changed:
            self._publisher_stop = True
            self._outbox_changed.notify_all()
        if self._publisher.is_alive():
            self._publisher.join()

    def pause(self):
        """Stop integrating (and /clock); returns whether it was already paused."""
        with self.lock:
            was, self._paused = self._paused, True
            self.lock.notify_all()
        return was

    def resume(self):
        with self.lock:
            self._paused = False
            self.lock.notify_all()

    def reset(self, target=None):
        """Back to the start state (``target`` None; the held inputs are forgotten) or on to
        ``target``; waits for the loop to take it. Returns whether it did."""
        with self.lock:
            self._reset_target = target
            self._reset_requested += 1
            request = self._reset_requested
            self.lock.notify_all()
            done = self.lock.wait_for(lambda: self._resets_done >= request or self._stop,
                                      timeout=RESET_TIMEOUT_S)
        return bool(done) and not self._stop

    def count(self, name, by=1):
        """Add to a counter of :data:`COUNTERS`."""
        with self.lock:
            self._stats[name] += by

    # -- readings (any thread) ----------------------------------------------------------

    @property
    def simulation_time_ns(self):
        """Simulation time of the last published state [ns]."""
        return self._sim_ns

    @property
    def paused(self):
        return self._paused

    @property
    def source(self):
        """Where the lambda of the current chunk comes from (SOURCE_*)."""
        return self._source

    def statistics(self, reset_max_step=False):
        """A copy of the counters with ``simulation_time_ns`` and ``input_lead_s`` (how long
        before its due time a paced chunk reads its input, None = one period; renewed only
        while paced), read at one instant; ``reset_max_step`` starts a new ``max_step_s``
        window."""
        with self.lock:
            out = dict(self._stats, simulation_time_ns=self._sim_ns, input_lead_s=self._lead_s)
            if reset_max_step:
                self._stats['max_step_s'] = 0.0
        return out

    def lateness_s(self):
        """Wall time by which each recent paced chunk was ready after its due time [s];
        negative = early (it then waited)."""
        with self.lock:
            return self._lateness.values()

    def input_delays_s(self):
        """Wall time from the arrival of each recent held input (a Commands or Lambda
        message accepted by its callback) to the end of publishing the first state that
        applies it (of the batch of states published with it) [s]: the zero-order hold, the
        input lead, the chunk's integration, the pacing wait and the publishing, without the
        transports."""
        with self.lock:
            return self._input_delays.values()

    # -- the thread ---------------------------------------------------------------------

    def _run(self):
        self._guarded(self._loop, 'the simulation loop')

    def _guarded(self, body, what):
        try:
            body()
        except Exception as err:  # noqa: B902 - a publish after shutdown raises RCLError
            if self._stop or not self._is_alive():
                return  # SIGINT shut the context down before the node stopped the loop
            self._log.fatal(f'{what} stopped: {err!r}')
            raise

    def _wait_for_commands(self, last_start_ns):
        """command_wait_s (under the lock): wait until a command stamped at or after
        ``last_start_ns`` has arrived, once any stamped command has."""
        inputs = self._inputs
        if self._command_wait_s <= 0.0 or not inputs.commands_missing(last_start_ns):
            return
        if not self.lock.wait_for(lambda: self._stop or
                                  not inputs.commands_missing(last_start_ns),
                                  timeout=self._command_wait_s):
            self._stats['command_wait_timeouts'] += 1
            self._log.warning(
                f'no command stamped at or after {last_start_ns * 1e-9:.3f} s within '
                f'command_wait_s = {self._command_wait_s:g} s: going on',
                throttle_duration_sec=5.0)

    def _next_input(self, sim_ns, started, dt_ns):
        """Under the lock: (reset, target, lambda, lambda per step or None, source, rtf,
        arrival of its input or None) of the next chunk, after any pause; None when
        stopping."""
        steps, inputs = self._steps, self._inputs
        while self._paused and not self._stop and self._reset_requested == self._resets_done:
            self.lock.wait()
        if self._stop:
            return None
        reset = self._reset_requested != self._resets_done
        target = self._reset_target if reset else None
        if reset and target is None:
            inputs.forget()
        changes = []
        if inputs.stamped and started and not reset:
            self._wait_for_commands(sim_ns + (steps - 1) * dt_ns)
            if self._stop:
                return None
            changes, late = inputs.due(sim_ns, steps, dt_ns)
            self._stats['commands_late'] += late
        lam, source = inputs.select()   # in force at the chunk's first step
        lam_steps = None
        if changes:
            if source != SOURCE_LAMBDA:
                lam_steps = np.tile(lam, (steps, 1))
                for j, lam_j in changes:
                    lam_steps[j:] = lam_j
                lam = lam_steps[-1]
            inputs.commands_lambda = changes[-1][1]
        return (reset, target, lam, lam_steps, source, self.real_time_factor,
                inputs.take_arrival())

    def _loop(self):
        model, steps = self._model, self._steps
        dt_ns = round(model.dt * 1e9)
        state = self.start_state
        sim_ns = 0
        publish_count = 0
        started = False
        anchor = None  # (wall time [s], sim_ns, rtf) of the pacing origin
        # a held lambda's steps, filled in place (np.tile made a new array per chunk)
        held = np.empty((steps, len(self._inputs.initial_lambda)))
        while True:
            if anchor is not None:
                self._wait_to_read_input(anchor, sim_ns + steps * dt_ns)
            with self.lock:
                if self._paused:
                    anchor = None
                nxt = self._next_input(sim_ns, started, dt_ns)
            if nxt is None:
                return
            reset, target, lam, lam_steps, source, rtf, arrival = nxt
            if source != self._source:
                self._log.info(f'input: {source}' + (
                    f' (no lambda message for {self._inputs.lambda_timeout_s:g} s)'
                    if self._source == SOURCE_LAMBDA and source == SOURCE_COMMANDS else ''))
                self._source = source
            if not started or reset:
                started = True
                if reset:
                    state = self.start_state if target is None else target
                self._published(state, lam, sim_ns, markers=True, wait=True)
                if reset:
                    with self.lock:
                        self._resets_done = self._reset_requested
                        self.lock.notify_all()
                continue
            if lam_steps is None:
                held[...] = lam
                lam_steps = held
            start = time.perf_counter()
            try:
                new_state, _ = model.advance(state, lam_steps)
            except DivergenceError as err:
                self._log.error(f'divergence at simulation time {sim_ns * 1e-9:.3f} s: {err}; '
                                f'{self._describe(state, lam, sim_ns)}')
                state = self.start_state
                with self.lock:
                    self._inputs.forget()
                    self._stats['divergences'] += 1
                self._published(state, self._inputs.initial_lambda, sim_ns, markers=True,
                                wait=True)
                anchor = None
                continue
            compute = time.perf_counter() - start
            self._time_compute(compute, steps * model.dt)
            state = new_state
            sim_ns += steps * dt_ns
            if rtf > 0.0:
                now = time.monotonic()
                if anchor is None or anchor[2] != rtf:
                    anchor = (now - compute, sim_ns - steps * dt_ns, rtf)
                due = anchor[0] + (sim_ns - anchor[1]) * 1e-9 / rtf
                with self.lock:
                    self._stats['paced_chunks'] += 1
                    self._lateness.append(now - due)
                    if now > due:
                        self._stats['deadline_misses'] += 1
                if now > due:
                    if now - due > MAX_LAG_S:
                        anchor = (now, sim_ns, rtf)  # give up catching up
                else:
                    with self.lock:  # a sleep that a stop interrupts
                        self.lock.wait_for(lambda: self._stop, timeout=due - now)
            else:
                anchor = None
            publish_count += 1
            self._published(state, lam, sim_ns, markers=publish_count % self._per_marker == 0,
                            arrival=arrival, computed=(steps, compute))

    def _wait_to_read_input(self, anchor, end_ns):
        """Paced: sleep until the input lead before the due time of the chunk that ends at
        ``end_ns`` (a stop, reset, pause or change of real_time_factor ends it early)."""
        rtf = self.real_time_factor
        if rtf != anchor[2] or rtf <= 0.0:
            return
        due = anchor[0] + (end_ns - anchor[1]) * 1e-9 / rtf
        lead = self._lead_s
        wait = due - (lead if lead is not None else self._steps * self._model.dt / rtf) \
            - time.monotonic()
        if wait > 0.0:
            with self.lock:
                self.lock.wait_for(lambda: self._stop or self._paused or
                                   self._reset_requested != self._resets_done or
                                   self.real_time_factor != rtf, timeout=wait)

    def _time_compute(self, compute, period_sim_s):
        """Keep a chunk's compute time [s] and, paced, renew the input lead
        (LEAD_PERCENTILE; a free run reads no input ahead, and the percentile cost it 10 us
        per chunk, as much as the rest of the loop's own work)."""
        computes = self._computes
        computes.append(compute)
        self._timed += 1
        rtf = self.real_time_factor
        if rtf > 0.0 and self._timed >= LEAD_WINDOW_MIN and \
                self._timed % LEAD_WINDOW_MIN == 0:
            period = period_sim_s / rtf
            lead = float(np.percentile(computes, LEAD_PERCENTILE)) + LEAD_MARGIN_S
            with self.lock:
                self._lead_s = min(lead, period)

    def _published(self, state, lam, sim_ns, markers, wait=False, arrival=None,
                   computed=None):
        """Queue a state for the publisher thread (waiting while the queue is full); with
        ``wait``, return once it is published. ``arrival``: when the input it applies first
        arrived [s, time.monotonic], or None; ``computed``: (steps, compute time [s]) of the
        chunk that made it, counted with the wait under one acquisition of the lock, or
        None."""
        item = (state, np.array(lam, float), sim_ns, markers, arrival)
        start = time.perf_counter()
        outbox, changed = self._outbox, self._outbox_changed
        with changed:
            while len(outbox) >= PUBLISH_QUEUE_CHUNKS:
                if not self._publisher.is_alive():
                    raise RuntimeError('the publisher thread has stopped')
                changed.notify_all()
                changed.wait(PUBLISHER_POLL_S)
            outbox.append(item)
            if self._publisher_idle and (wait or self.real_time_factor > 0.0 or
                                         len(outbox) >= FREE_RUN_WAKE_CHUNKS):
                changed.notify_all()
        if not self._publisher.is_alive():
            raise RuntimeError('the publisher thread has stopped')
        self._queued += 1
        with self.lock:
            stats = self._stats
            stats['publish_wait_s'] += time.perf_counter() - start
            if computed is not None:
                steps, compute = computed
                stats['steps'] += steps
                stats['compute_s'] += compute
                stats['max_step_s'] = max(stats['max_step_s'], compute / steps)
            if wait:
                while (self._published_count < self._queued and not self._stop
                       and self._publisher.is_alive()):
                    self._publisher_done.wait(PUBLISHER_POLL_S)

    def _run_publisher(self):
        self._guarded(self._publish_queued, 'the publisher thread')

    def _publish_queued(self):
        outbox, changed = self._outbox, self._outbox_changed
        while True:
            # every state queued so far in one call: when behind (the thread waited for
            # the interpreter lock, or for a core), it catches up at the cost of one wake-up
            with changed:
                while not outbox and not self._publisher_stop:
                    self._publisher_idle = True
                    changed.wait(FREE_RUN_FLUSH_S if self.real_time_factor <= 0.0 else
                                 PUBLISHER_POLL_S)
                self._publisher_idle = False
                items = list(outbox)
                outbox.clear()
                changed.notify_all()   # a loop waiting for room
                if not items:   # stopping, and everything is published
                    return
            self._publish_batch(items)

    def _publish_batch(self, items):
        """Publish queued (state, lam, sim_ns, markers, arrival) items, in order."""
        start = time.perf_counter()
        self._publish([item[:4] for item in items])
        with self.lock:
            now = time.monotonic()
            for _, _, _, _, arrival in items:
                if arrival is not None:
                    self._input_delays.append(now - arrival)
            self._sim_ns = items[-1][2]
            self._published_count += len(items)
            stats = self._stats
            stats['publishes'] += len(items)
            stats['markers'] += sum(bool(item[3]) for item in items)
            stats['publish_s'] += time.perf_counter() - start
            self._publisher_done.notify_all()
