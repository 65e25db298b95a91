"""Benchmark of the node pipeline: simulator (+ acoustics, fitter, recorder) as composed by
bringup.

Everything runs in this process, as in ``bringup``, in a ROS domain of its own (random
unless ``--domain-id`` or ``ROS_DOMAIN_ID``) (one context, an executor per node);
the simulator's parameters come from ``config/simulator.yaml`` unless changed below.

(a) Paced at real_time_factor 1.0 for ``--duration-s`` (default 10 s) of simulation,
    publishing at 200 Hz, with the acoustics node (formants of every state, audio, tract
    markers: issue 24; ``--acoustics off`` leaves it out, ``--acoustics both`` runs the
    first variant below without it too, for comparison) and the recorder recording every
    topic into a bag (temporary unless ``--output``). A probe node changes the input
    (Commands through the command basis when it is available, else raw Lambda; say
    ``--input`` to choose) at intervals of wall time drawn uniformly from 0.5-1.5 x
    ``--input-period-s``, so that its arrival falls evenly over the chunk grid (a period
    that is a multiple of the publish period measured one phase of the zero-order hold: a
    latency that moved by 8 ms from run to run), and subscribes to ``muscle_state``.
    Reported:

    - step-deadline misses: chunks (one publish period of steps) whose state was ready
      after its wall-clock due time, as a percentage of the paced chunks, from the
      simulator's own counters; with the lateness of the whole run (simulation time behind
      wall time at the end);
    - messages lost: for each state topic and ``/clock``, the simulator's publish count
      minus the distinct stamps in the bag, and the holes in the bag's stamp grid (stamps
      must be one publish period apart); for the probe's input topic, published minus
      recorded;
    - latency of the input: wall time from publishing an input message to receiving the
      first ``muscle_state`` whose ``lambda_m`` (the lambda applied during the chunk that
      ends at its stamp) equals the lambda of that input (``CommandBasis.to_lambda`` of the
      commands, or the raw lambda), p50 / p99 / max. It includes the zero-order hold (the
      input applies from the next chunk), the chunk's integration, the pacing wait and
      both transports; beside it the part inside the simulator, from the input's arrival
      at its callback to the end of publishing the first state that applies it (the
      simulator's ``input_delays_s``, ``input_delay_p50_ms`` / ``_p99_ms`` in its
      diagnostics), p50 / p99;
    - with acoustics: the formants published and recorded against the states published
      (one per state), the audio chunks published and recorded, the seconds of audio
      against the seconds simulated, the invalid states, and the node's compute time per
      state (area function, formants, synthesis of its 5 ms of sound), p50 / max.

(b) Free run (real_time_factor 0, no recorder) for ``--free-run-s`` of wall time each:
    publishing at 200 Hz and at every step (1000 Hz), then at 200 Hz again with Python's
    default thread switch interval (5 ms) instead of the simulator's ``switch_interval_s``.
    Reported: achieved real-time factor, and as a same-run baseline the core alone
    (``Model.advance`` in chunks of the same length, nothing published) with the ratio
    node / core. Without the acoustics node: a free run is the simulator's throughput, and
    at 20 x real time the acoustics (about 1 ms per state) could follow only a part of the
    states.

Run::

    bench_pipeline                  # human-readable report
    bench_pipeline --json           # exactly one JSON object on stdout
    bench_pipeline --duration-s 3 --free-run-s 2
    bench_pipeline --skip-paced     # the free runs (b) alone
"""

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from std_srvs.srv import Trigger
from vocaltract.io.bag import read_bag
from vocaltract.control.commands import ALL_COMMANDS, load_basis
from vocaltract.errors import ConfigError, VocalTractError
from vocaltract.physics.model import Model
from vocaltract_msgs.msg import Commands, Lambda, MuscleState
from vocaltract_ros import bringup, topics
from vocaltract_ros.acoustics_process import AcousticsProcess
from vocaltract_ros.recorder_process import RecorderProcess
from vocaltract_ros.spin import init, NodeExecutors, report_failure

#: Targets (issue 19): free run publishing at 200 Hz at least this real-time factor and
#: this fraction of the core alone; paced at 1.0 with the recorder, at most this percentage
#: of the chunks late by more than a publish period, lateness p99 and input latency p99 at
#: most these [ms].
TARGET_FREE_RUN_RTF = 20.0
TARGET_FREE_RUN_RATIO = 0.8
TARGET_LATE_PERCENT = 1.0
TARGET_LATENESS_P99_MS = 5.0
TARGET_INPUT_P99_MS = 10.0
#: Input values the probe alternates between: jaw_rotation [SD] or lambda / rest [1].
COMMAND_VALUES = (1.0, -1.0)
LAMBDA_RATIOS = (0.97, 0.985)
#: The probe's intervals are drawn uniformly from this range x --input-period-s [1], from a
#: generator with this seed.
PROBE_INTERVAL_RANGE = (0.5, 1.5)
PROBE_SEED = 19
#: Two lambdas are the same input if they agree to this [m].
MATCH_ATOL_M = 1e-12
#: Publish rates of the free runs [Hz].
FREE_RUN_RATES_HZ = (200.0, 1000.0)
#: The interpreter's default thread switch interval [s]: a last free run at 200 Hz with it
#: shows what the simulator's switch_interval_s does.
PYTHON_SWITCH_INTERVAL_S = 0.005
#: Publish rate of the paced runs [Hz].
PACED_RATE_HZ = 200.0
#: Longest wait for the processes of the separate run to come up [s] (a cold numba cache
#: compiles for a minute).
SEPARATE_START_S = 180.0


class Probe(Node):
    """Changes the simulator's input at random wall-clock intervals; times its echo in
    MuscleState."""

    def __init__(self, kind, basis, rest_lengths, fibre_names, period_s, context=None):
        super().__init__('bench_pipeline_probe', context=context)
        self.kind = kind
        self._basis = basis
        self._rest = rest_lengths
        self._names = list(fibre_names)
        self._lock = threading.Lock()
        self._pending = []       # (wall time published [s], lambda expected)
        self.latencies = []      # [s]
        self.published = 0
        self.unmatched = 0
        self._count = 0
        msg_type, topic = (Commands, topics.COMMANDS) if kind == 'commands' else \
            (Lambda, topics.LAMBDA)
        self._publisher = self.create_publisher(msg_type, topic, 10)
        self._subscription = self.create_subscription(MuscleState, topics.MUSCLE_STATE,
                                                      self._on_muscles, 100)
        self._period_s = period_s
        self._rng = np.random.default_rng(PROBE_SEED)
        self._timer = self.create_timer(period_s, self._tick,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.running = False

    def _next(self):
        """(message, lambda it must produce)."""
        k = self._count % 2
        self._count += 1
        if self.kind == 'commands':
            a = np.zeros(len(ALL_COMMANDS))
            a[0] = COMMAND_VALUES[k]
            msg = Commands(jaw_rotation=float(a[0]))
            return msg, self._basis.to_lambda(a)
        lam = self._rest * LAMBDA_RATIOS[k]
        return Lambda(fibre_names=self._names, lambda_m=lam.tolist()), lam

    def _tick(self):
        # the next interval (rcl applies a new period from the call after the next)
        self._timer.timer_period_ns = round(
            self._rng.uniform(*PROBE_INTERVAL_RANGE) * self._period_s * 1e9)
        if not self.running:
            return
        msg, lam = self._next()
        with self._lock:
            if self._pending:  # the previous one never showed up before this one
                self.unmatched += len(self._pending)
                self._pending = []
            self._pending.append((time.monotonic(), lam))
        self._publisher.publish(msg)
        self.published += 1

    def _on_muscles(self, msg):
        now = time.monotonic()
        with self._lock:
            if not self._pending:
                return
            sent, lam = self._pending[0]
            if np.allclose(np.asarray(msg.lambda_m), lam, rtol=0.0, atol=MATCH_ATOL_M):
                self.latencies.append(now - sent)
                self._pending.pop(0)


def _parse_args(argv):
    parser = argparse.ArgumentParser(prog='bench_pipeline', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--duration-s', type=float, default=10.0,
                        help='simulation time of the paced run (a) [s] (default 10)')
    parser.add_argument('--free-run-s', type=float, default=5.0,
                        help='wall time of each free run (b) [s] (default 5)')
    parser.add_argument('--input', choices=('auto', 'commands', 'lambda'), default='auto',
                        help='input the probe publishes (auto: commands if the basis loads)')
    parser.add_argument('--input-period-s', type=float, default=0.1,
                        help='wall time between input changes [s] (default 0.1)')
    parser.add_argument('--basis-file', help='command basis file (default: the simulator\'s)')
    parser.add_argument('--output', type=Path, help='keep the bag of (a) here')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID if set, else '
                             'a random one in 1..101, so other nodes on this host do not mix '
                             'in)')
    parser.add_argument('--acoustics', choices=('on', 'off', 'both'), default='on',
                        help='the acoustics node in the paced runs (a): on (default), off, '
                             'or both (the first variant once more without it)')
    parser.add_argument('--skip-paced', action='store_true',
                        help='run only the free runs (b)')
    parser.add_argument('--json', action='store_true',
                        help='print exactly one JSON object on stdout, nothing else')
    args = parser.parse_args(argv)
    for name in ('duration_s', 'free_run_s', 'input_period_s'):
        if getattr(args, name) <= 0:
            parser.error(f'--{name.replace("_", "-")} must be > 0 s')
    return args


def _percentiles(values_s):
    if not values_s:
        return {'count': 0, 'p50_ms': None, 'p99_ms': None, 'max_ms': None}
    ms = np.asarray(values_s) * 1e3
    return {'count': int(ms.size), 'p50_ms': float(np.percentile(ms, 50)),
            'p99_ms': float(np.percentile(ms, 99)), 'max_ms': float(ms.max())}


def _grid_losses(data, period_ns):
    """Distinct stamps and holes in the stamp grid of one topic of the bag."""
    stamps = np.unique(data['header.stamp.sec'].astype(np.int64) * 1_000_000_000
                       + data['header.stamp.nanosec'].astype(np.int64)) \
        if 'header.stamp.sec' in data.fields else \
        np.unique(data['clock.sec'].astype(np.int64) * 1_000_000_000
                  + data['clock.nanosec'].astype(np.int64))
    if stamps.size < 2:
        return int(stamps.size), 0
    expected = (stamps[-1] - stamps[0]) // period_ns + 1
    return int(stamps.size), int(expected - stamps.size)


def paced_run(args, context, model, recorder_in_process=False, acoustics=True):
    """Part (a) as bringup composes the nodes (the fitter and, with ``acoustics``, the
    acoustics node composed; the recorder a child process, or composed with
    ``recorder_in_process``); returns its figures."""
    tmp = None
    if args.output is None:
        tmp = tempfile.mkdtemp(prefix='bench_pipeline-')
        bag = Path(tmp) / 'bag'
    else:
        bag = args.output
    extra = [Parameter('real_time_factor', value=1.0),
             Parameter('publish_rate_hz', value=PACED_RATE_HZ)]
    opts = bringup.options(no_commander=True, output=str(bag), basis_file=args.basis_file,
                           duration_s=args.duration_s, recorder_in_process=recorder_in_process,
                           no_acoustics=not acoustics)
    composed = bringup.Bringup(opts, context=context, model=model,
                               simulator_parameters=extra)
    sim = composed.simulator
    kind = args.input
    if kind == 'auto':
        kind = 'commands' if sim.basis is not None else 'lambda'
    if kind == 'commands' and sim.basis is None:
        composed.destroy()
        raise RuntimeError('--input commands: the simulator has no command basis (see its '
                           'warning); use --basis-file or --input lambda')
    probe = Probe(kind, sim.basis, model.rest_lengths(), model.fibre_names,
                  args.input_period_s, context=context)
    composed._add(probe)
    try:
        composed.start()
        deadline = time.monotonic() + 10.0  # the simulator and the recorder
        while probe._publisher.get_subscription_count() < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        probe.running = True
        composed.run(threading.Event())
        probe.running = False
        lateness = sim.lateness_s()
        delays = sim.input_delays_s()
        summary = composed.finish()
        if composed.acoustics is not None and summary['acoustics'] is not None and \
                hasattr(composed.acoustics, 'state_times_s'):    # composed: every time
            summary['acoustics']['state_times_s'] = composed.acoustics.state_times_s()
    finally:
        composed.destroy()
    stats = summary['simulator']
    late_ms = lateness * 1e3
    timing = {
        'simulation_time_s': summary['simulation_time_s'],
        'wall_time_s': summary['wall_time_s'],
        'paced_chunks': stats['paced_chunks'], 'deadline_misses': stats['deadline_misses'],
        'late_by_more_than_a_period': int(np.sum(late_ms > 1e3 / PACED_RATE_HZ)),
        'lateness_ms': {'p50': float(np.percentile(late_ms, 50)),
                        'p99': float(np.percentile(late_ms, 99)),
                        'max': float(late_ms.max())} if late_ms.size else None,
        'step_compute_mean_us': stats['compute_s'] / max(stats['steps'], 1) * 1e6,
        'publish_mean_us': stats['publish_s'] / max(stats['publishes'], 1) * 1e6,
        'input_delay_ms': {k: v for k, v in _percentiles(list(delays)).items()
                           if k in ('p50_ms', 'p99_ms')}}
    try:
        return _paced_figures('bringup, recorder ' + ('composed' if recorder_in_process else
                                                      'in a child process') +
                              (', acoustics on' if acoustics else ', acoustics off'),
                              timing, stats['publishes'], bag, probe, summary['bag_complete'],
                              args, model, keep=tmp is None, acoustics=summary['acoustics'])
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _paced_figures(variant, timing, publishes, bag, probe, bag_complete, args, model, keep,
                   acoustics=None):
    """The figures of one paced run: ``timing`` (the simulator's counters and lateness), the
    messages lost (publish counts against the bag and holes in its stamp grid), the input
    latency of the probe, the acoustics node's output (``acoustics``: its statistics, with
    ``state_times_s``, or None without it) and the core alone paced the same way as same-run
    baseline."""
    data = read_bag(bag)
    period_ns = round(1e9 / PACED_RATE_HZ)
    lost = {}
    for topic in (topics.CLOCK, topics.ARTICULATOR_STATE, topics.MESH_STATE,
                  topics.MUSCLE_STATE):
        name = topic if topic.startswith('/') else '/' + topic
        recorded, holes = _grid_losses(data[name], period_ns) if name in data else (0, 0)
        lost[name] = {'published': publishes, 'recorded': recorded,
                      'lost': publishes - recorded, 'grid_holes': holes}
    input_topic = '/' + (topics.COMMANDS if probe.kind == 'commands' else topics.LAMBDA)
    recorded = len(data[input_topic]) if input_topic in data else 0
    lost[input_topic] = {'published': probe.published, 'recorded': recorded,
                         'lost': probe.published - recorded, 'grid_holes': 0}
    sound = None
    if acoustics is not None:
        sound = _acoustics_figures(acoustics, data, publishes, timing['simulation_time_s'])
        for name in ('formants', 'audio'):
            lost['/' + name] = sound['messages'][name]
    chunks = max(timing['paced_chunks'], 1)
    baseline_miss, baseline_late, baseline_step = core_paced(model, 5, min(args.duration_s, 5.0))
    return {
        'variant': variant,
        'core_paced_deadline_miss_percent': baseline_miss,
        'core_paced_late_by_more_than_a_period_percent': baseline_late,
        'core_paced_step_compute_mean_us': baseline_step,
        'simulation_time_s': timing['simulation_time_s'],
        'wall_time_s': timing['wall_time_s'],
        'real_time_factor_achieved': timing['simulation_time_s'] / timing['wall_time_s'],
        'paced_chunks': timing['paced_chunks'],
        'deadline_misses': timing['deadline_misses'],
        'deadline_miss_percent': 100.0 * timing['deadline_misses'] / chunks,
        'late_by_more_than_a_period_percent':
            100.0 * timing['late_by_more_than_a_period'] / chunks,
        'lateness_ms': timing['lateness_ms'],
        'lag_at_end_s': timing['wall_time_s'] - timing['simulation_time_s'],
        'step_compute_mean_us': timing['step_compute_mean_us'],
        'publish_mean_us': timing['publish_mean_us'],
        'messages': lost,
        'messages_lost_total': int(sum(max(v['lost'], 0) + v['grid_holes']
                                       for v in lost.values())),
        'input': probe.kind,
        'input_latency': _percentiles(probe.latencies),
        'input_delay_in_simulator': timing['input_delay_ms'],
        'inputs_published': probe.published,
        'inputs_not_seen': probe.unmatched,
        'acoustics': sound,
        'bag_complete': bag_complete,
        'bag': str(bag) if keep else None,
    }


def _acoustics_figures(stats, data, states, simulated_s):
    """Formants and audio of one paced run: the node's counters ``stats`` (with its
    ``state_times_s``, or its diagnostics' ``state_time_p50_ms`` / ``_max_ms``) against the
    ``states`` the simulator published and the bag ``data``."""
    formants = len(data['/formants']) if '/formants' in data else 0
    audio = len(data['/audio']) if '/audio' in data else 0
    times_ms = np.asarray(stats.get('state_times_s', []), float) * 1e3
    p50 = float(np.median(times_ms)) if times_ms.size else stats.get('state_time_p50_ms')
    worst = float(times_ms.max()) if times_ms.size else stats.get('state_time_max_ms')
    rate = stats['sample_rate_hz']
    return {
        'states_published': states,
        'states_without_formants': states - stats['formants'],
        'states_missed_by_the_node': stats['states_missed'],
        'invalid_states': stats['invalid'],
        'audio_s': stats['audio_samples'] / rate,
        'simulated_s': simulated_s,
        'sample_rate_hz': rate,
        'state_time_p50_ms': None if p50 is None else float(p50),
        'state_time_max_ms': None if worst is None else float(worst),
        'messages': {
            # every formants message of the node in the bag; grid_holes: states with none
            'formants': {'published': stats['formants'], 'recorded': formants,
                         'lost': stats['formants'] - formants,
                         'grid_holes': max(states - stats['formants'], 0)},
            'audio': {'published': stats['audio_chunks'], 'recorded': audio,
                      'lost': stats['audio_chunks'] - audio, 'grid_holes': 0}},
    }


def separate_run(args, context, model, acoustics=True):
    """Part (a) with the simulator, the recorder and (with ``acoustics``) the acoustics node
    as processes of their own (as ``ros2 launch`` starts them), the probe in this process;
    the simulator's counters and lateness from its last ``diagnostics``, the acoustics
    node's from its ``~/statistics``."""
    lib = Path(get_package_prefix('vocaltract_ros')) / 'lib' / 'vocaltract_ros'
    config = bringup.check_config_dir(None)
    tmp = tempfile.mkdtemp(prefix='bench_pipeline-')
    bag = Path(tmp) / 'bag'
    sim_args = [str(lib / 'simulator'), '--ros-args', '--params-file',
                str(config / 'simulator.yaml'), '-p', 'real_time_factor:=1.0',
                '-p', f'publish_rate_hz:={PACED_RATE_HZ}', '-p', 'start_paused:=true']
    if args.basis_file:
        sim_args += ['-p', f'basis_file:={args.basis_file}']
    recorder = RecorderProcess(config / 'recorder.yaml', str(bag))
    simulator = subprocess.Popen(sim_args, stdin=subprocess.DEVNULL)
    sound = AcousticsProcess(config / 'acoustics.yaml') if acoustics else None
    node = rclpy.create_node('bench_pipeline_separate', context=context)
    basis = None
    if args.input != 'lambda':
        try:
            basis = load_basis(args.basis_file or None).in_order(model.fibre_names)
        except ConfigError:
            pass
    kind = args.input if args.input != 'auto' else ('commands' if basis else 'lambda')
    probe = Probe(kind, basis, model.rest_lengths(), model.fibre_names, args.input_period_s,
                  context=context)
    diagnostics = []

    def on_diagnostics(msg):   # the simulator's (the acoustics node reports on it too)
        if msg.status and msg.status[0].name.startswith('simulator'):
            diagnostics.append(msg)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, 10)
    executors = NodeExecutors(context=context, name='bench_pipeline_separate')
    executors.add_node(node)
    executors.add_node(probe)
    executors.start()

    clients = {}

    def call(service):
        client = clients.setdefault(service, node.create_client(Trigger, service))
        if not client.wait_for_service(timeout_sec=SEPARATE_START_S):
            raise RuntimeError(f'no service {service} within {SEPARATE_START_S:g} s')
        future = client.call_async(Trigger.Request())
        deadline = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        return future.done() and future.result().success

    def values(msg):
        return {kv.key: kv.value for kv in msg.status[0].values}

    try:
        deadline = time.monotonic() + SEPARATE_START_S
        # the simulator's state topics exist (its model is built), the recorder has
        # subscribed to them on its side, both listen to the probe, and the simulator's
        # writers have matched the recorder's readers (the first 0.5 s of the run was lost
        # when the simulator started before)
        while not (all(node.count_publishers(t) for t in bringup.STATE_TOPICS) and
                   call('/recorder/ready') and probe._publisher.get_subscription_count() >= 2
                   and diagnostics and
                   int(values(diagnostics[-1])['state_subscriptions_matched']) >= 1 and
                   (sound is None or min((sound.statistics(node) or {}).get(k, 0) for k in
                                         ('matched', 'output_matched')) >= 1)):
            if time.monotonic() > deadline or recorder.error or (sound and sound.error):
                raise RuntimeError(f'the recorder or the acoustics node did not get ready: '
                                   f'{recorder.error or (sound and sound.error)}')
            time.sleep(0.05)
        wall0 = time.monotonic()
        call('/simulator/resume')
        probe.running = True
        while not diagnostics or float(values(diagnostics[-1])['simulation_time_s']) < \
                args.duration_s:
            if simulator.poll() is not None:
                raise RuntimeError(f'the simulator exited with status {simulator.returncode}')
            time.sleep(0.05)
        probe.running = False
        call('/simulator/pause')
        seen = len(diagnostics)
        while len(diagnostics) == seen:   # a report from after the pause
            time.sleep(0.05)
        v = values(diagnostics[-1])
        wall = time.monotonic() - wall0
        sound_stats = None
        deadline = time.monotonic() + bringup.ACOUSTICS_DRAIN_S
        while sound is not None and time.monotonic() < deadline:   # every state taken
            sound_stats = sound.statistics(node)
            if sound_stats and sound_stats['states'] + sound_stats['unpaired'] + \
                    sound_stats['states_missed'] >= int(v['publishes']):
                break
            time.sleep(0.05)
    finally:
        probe.running = False
        # the recorder first, while the paused simulator's writers still exist to deliver what
        # is on its way (a writer whose process has exited does not: the bag lost its last
        # 0.2 s when the simulator was stopped first)
        complete = recorder.finish()
        if sound is not None:
            sound.finish()
        simulator.send_signal(signal.SIGINT)
        simulator.wait(timeout=30)
        executors.stop()
        node.destroy_node()
        probe.destroy_node()
    timing = {
        'simulation_time_s': float(v['simulation_time_s']), 'wall_time_s': wall,
        'paced_chunks': int(v['paced_chunks']), 'deadline_misses': int(v['deadline_misses']),
        'late_by_more_than_a_period': int(v['late_by_more_than_a_period']),
        'lateness_ms': {'p50': float(v['lateness_p50_ms']),
                        'p99': float(v['lateness_p99_ms']),
                        'max': float(v['lateness_max_ms'])},
        'step_compute_mean_us': float(v['step_time_mean_us']),
        'publish_mean_us': float(v['publish_time_mean_us']),
        'input_delay_ms': {'p50_ms': float(v['input_delay_p50_ms'] or 'nan'),
                           'p99_ms': float(v['input_delay_p99_ms'] or 'nan')}}
    try:
        return _paced_figures(
            'separate processes (simulator, recorder' + (', acoustics)' if acoustics else
                                                         ')'), timing,
            int(v['publishes']), bag, probe, complete, args, model, keep=False,
            acoustics=sound_stats)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def core_paced(model, steps_per_chunk, sim_s):
    """Same-run baseline of (a): the core alone (no ROS, nothing published) paced at 1.0 by
    the same rule as the simulator (compute a chunk, then sleep until it is due); returns
    (deadline-miss percentage, lateness > one period percentage, mean compute per step
    [us]). What it misses is the machine's scheduling (other processes, timer slack), not
    the nodes."""
    state = model.rest_state()
    lam = np.tile(model.rest_lengths() - 0.002, (steps_per_chunk, 1))
    state, _ = model.advance(state, lam)
    period = steps_per_chunk * model.dt
    chunks = max(int(round(sim_s / period)), 1)
    late = np.empty(chunks)
    compute = 0.0
    anchor = time.monotonic()
    for k in range(chunks):
        start = time.perf_counter()
        state, _ = model.advance(state, lam)
        compute += time.perf_counter() - start
        due = anchor + (k + 1) * period
        now = time.monotonic()
        late[k] = now - due
        if now < due:
            time.sleep(due - now)
    return (float(100.0 * np.mean(late > 0)), float(100.0 * np.mean(late > period)),
            1e6 * compute / (chunks * steps_per_chunk))


def core_rtf(model, steps_per_chunk, wall_s):
    """Real-time factor of Model.advance alone in chunks of ``steps_per_chunk``."""
    state = model.rest_state()
    lam = np.tile(model.rest_lengths() - 0.002, (steps_per_chunk, 1))
    state, _ = model.advance(state, lam)
    steps = 0
    start = time.perf_counter()
    while time.perf_counter() - start < wall_s:
        state, _ = model.advance(state, lam)
        steps += steps_per_chunk
    return steps * model.dt / (time.perf_counter() - start)


def free_run(args, context, model, rate_hz, switch_interval_s=None):
    """Part (b) at one publish rate (and the simulator's thread switch interval [s], None =
    config/simulator.yaml's); returns its figures."""
    extra = [Parameter('real_time_factor', value=0.0),
             Parameter('publish_rate_hz', value=rate_hz)]
    if switch_interval_s is not None:
        extra.append(Parameter('switch_interval_s', value=switch_interval_s))
    opts = bringup.options(no_commander=True, no_fitter=True, no_recorder=True,
                           no_acoustics=True, basis_file=args.basis_file)
    composed = bringup.Bringup(opts, context=context, model=model,
                               simulator_parameters=extra)
    try:
        composed.start()
        time.sleep(args.free_run_s)
        summary = composed.finish()
    finally:
        composed.destroy()
    steps = round(1.0 / (rate_hz * model.dt))
    baseline = core_rtf(model, steps, min(args.free_run_s, 3.0))
    stats = summary['simulator']
    return {
        'publish_rate_hz': rate_hz,
        'switch_interval_s': sys.getswitchinterval(),
        'real_time_factor': summary['real_time_factor_achieved'],
        'core_real_time_factor': baseline,
        'ratio_node_to_core': summary['real_time_factor_achieved'] / baseline,
        'step_compute_mean_us': stats['compute_s'] / max(stats['steps'], 1) * 1e6,
        'publish_mean_us': stats['publish_s'] / max(stats['publishes'], 1) * 1e6,
        'publishes': stats['publishes'],
    }


def _report(result):
    lines = []
    for a in result['paced']:
        lines += _report_paced(a)
    _report_free(result, lines)
    return '\n'.join(lines)


def _report_paced(a):
    lat = a['input_latency']
    lines = [
        f'bench_pipeline (a), {a["variant"]}: paced at 1.0, 200 Hz, recorder on: '
        f'{a["simulation_time_s"]:.2f} s simulated in {a["wall_time_s"]:.2f} s wall (RTF '
        f'{a["real_time_factor_achieved"]:.3f})',
        f'  step-deadline misses: {a["deadline_misses"]} of {a["paced_chunks"]} chunks = '
        f'{a["deadline_miss_percent"]:.1f} %; simulation behind wall time at the end by '
        f'{a["lag_at_end_s"] * 1e3:.0f} ms',
        '  chunk ready after its due time: ' + (
            f'p50 {a["lateness_ms"]["p50"]:.2f} ms, p99 {a["lateness_ms"]["p99"]:.2f} ms, max '
            f'{a["lateness_ms"]["max"]:.2f} ms (negative = early); late by more than one '
            f'publish period (5 ms): {a["late_by_more_than_a_period_percent"]:.1f} %'
            if a['lateness_ms'] else
            'no paced chunks'),
        f'  same-run baseline, the core alone paced the same way (no ROS): misses '
        f'{a["core_paced_deadline_miss_percent"]:.1f} %, late by more than a period '
        f'{a["core_paced_late_by_more_than_a_period_percent"]:.1f} %, step compute '
        f'{a["core_paced_step_compute_mean_us"]:.0f} us/step (free running it is faster: '
        f'each paced chunk starts after a sleep)',
        f'  step compute {a["step_compute_mean_us"]:.0f} us/step, publish '
        f'{a["publish_mean_us"]:.0f} us per publish period',
        f'  messages lost: {a["messages_lost_total"]} in total',
    ]
    for topic, v in a['messages'].items():
        lines.append(f'    {topic:20s} published {v["published"]:6d} recorded '
                     f'{v["recorded"]:6d} lost {v["lost"]:4d} grid holes {v["grid_holes"]}')
    sound = a['acoustics']
    if sound is not None:
        with_formants = sound['states_published'] - sound['states_without_formants']
        lines.append(
            f'  acoustics: formants for {with_formants} of {sound["states_published"]} states '
            f'({sound["invalid_states"]} invalid), '
            f'{sound["audio_s"]:.2f} s of audio at {sound["sample_rate_hz"]} Hz for '
            f'{sound["simulated_s"]:.2f} s simulated; per state p50 '
            f'{sound["state_time_p50_ms"]:.2f} ms, max {sound["state_time_max_ms"]:.2f} ms')
    if lat['count']:
        lines.append(f'  {a["input"]} -> muscle_state echo latency ({lat["count"]} inputs): '
                     f'p50 {lat["p50_ms"]:.1f} ms, p99 {lat["p99_ms"]:.1f} ms, max '
                     f'{lat["max_ms"]:.1f} ms; not seen: {a["inputs_not_seen"]}')
        inside = a['input_delay_in_simulator']
        lines.append(f'    of which in the simulator (arrival at its callback to the end of '
                     f'publishing): p50 {inside["p50_ms"]:.1f} ms, p99 {inside["p99_ms"]:.1f} '
                     f'ms; the rest is the transports and the probe\'s callbacks')
    else:
        lines.append('  no input latency measured')
    return lines


def _report_free(result, lines):
    for b in result['free_run']:
        lines.append(
            f'bench_pipeline (b): free run publishing at {b["publish_rate_hz"]:g} Hz, thread '
            f'switch interval {b["switch_interval_s"] * 1e3:g} ms: RTF '
            f'{b["real_time_factor"]:.2f}; core alone {b["core_real_time_factor"]:.2f}; '
            f'node / core = {b["ratio_node_to_core"]:.2f} (step {b["step_compute_mean_us"]:.0f} '
            f'us, publish {b["publish_mean_us"]:.0f} us)')
    b = result['free_run'][0]
    lines.append(f'targets: free run at 200 Hz >= {TARGET_FREE_RUN_RATIO:g} x the core and >= '
                 f'{TARGET_FREE_RUN_RTF:g}: '
                 f'{"met" if _free_run_met(b) else "NOT met"}')
    for a in result['paced']:
        lines.append(f'targets, {a["variant"]}: late by more than a period <= '
                     f'{TARGET_LATE_PERCENT:g} %, lateness p99 <= {TARGET_LATENESS_P99_MS:g} ms, '
                     f'input latency p99 <= {TARGET_INPUT_P99_MS:g} ms, nothing lost: '
                     f'{"met" if _paced_met(a) else "NOT met"}')


def _free_run_met(b):
    return b['real_time_factor'] >= max(TARGET_FREE_RUN_RTF,
                                        TARGET_FREE_RUN_RATIO * b['core_real_time_factor'])


def _paced_met(a):
    lat = a['input_latency']
    return (a['late_by_more_than_a_period_percent'] <= TARGET_LATE_PERCENT
            and a['lateness_ms'] is not None
            and a['lateness_ms']['p99'] <= TARGET_LATENESS_P99_MS
            and lat['count'] and lat['p99_ms'] <= TARGET_INPUT_P99_MS
            and a['messages_lost_total'] == 0)


def main(args=None):
    """Console script; exit status 0 if the runs completed and nothing was lost."""
    argv = sys.argv if args is None else list(args)
    options = _parse_args(remove_ros_args(argv)[1:])
    print(f'bench_pipeline: ROS_DOMAIN_ID={bringup.choose_domain(options.domain_id)}',
          file=sys.stderr)
    try:
        init(args=[argv[0], *bringup.params_file_args(bringup.check_config_dir(None)), '--',
                   *argv[1:]])
        model = Model.from_config()
        sound = options.acoustics != 'off'
        paced = [] if options.skip_paced else [
            paced_run(options, None, model, acoustics=sound),
            paced_run(options, None, model, recorder_in_process=True, acoustics=sound),
            separate_run(options, None, model, acoustics=sound)]
        if options.acoustics == 'both' and not options.skip_paced:
            paced.append(paced_run(options, None, model, acoustics=False))
        free = [free_run(options, None, model, rate) for rate in FREE_RUN_RATES_HZ]
        free.append(free_run(options, None, model, FREE_RUN_RATES_HZ[0],
                             switch_interval_s=PYTHON_SWITCH_INTERVAL_S))
    except (RuntimeError, VocalTractError) as err:
        report_failure(err)
        return 2
    finally:
        rclpy.try_shutdown()
    result = {'ros_domain_id': int(os.environ['ROS_DOMAIN_ID']), 'paced': paced,
              'free_run': free,
              'targets_met': {'free_run_200_hz': bool(_free_run_met(free[0])),
                              **{p['variant']: bool(_paced_met(p)) for p in paced}}}
    print(json.dumps(result) if options.json else _report(result), flush=True)
    return 0 if all(p['messages_lost_total'] == 0 and p['bag_complete'] for p in paced) else 1


if __name__ == '__main__':
    sys.exit(main())
