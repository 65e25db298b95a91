"""Benchmark of a Commands flood: the paced simulator and the recorder under 10-20 kHz of
valid Commands (issue 25, part 5).

For each rate of ``--rates-hz`` (default 10000 and 20000 Hz), a run of its own: the nodes
composed as ``bringup`` composes them (the simulator in this process, paced at
real_time_factor 1.0 and publishing at 200 Hz, its parameters from ``config/simulator.yaml``;
the recorder a child process recording every topic into a temporary bag; no commander, no
fitter, no acoustics node: ``--acoustics`` adds it as bringup does), in a ROS domain of its
own (random unless ``--domain-id`` or ``ROS_DOMAIN_ID``). After ``--before-s`` of quiet
simulation, a flood publisher in a separate process (this module with ``--publisher``)
sends valid Commands on ``commands`` at the rate for ``--flood-s`` seconds (paced on the
wall clock in bursts of what is due; reliable, keep last ``--qos-depth``, the commander's
QoS), each stamped with its publish time [wall clock, ns since the epoch] and numbered in
``header.frame_id``; then ``--after-s`` more of simulation, and the recorder finishes its
bag. Reported for each rate:

- the flood rate achieved: messages published / (last publish - first publish) [Hz];
- the simulator's lateness during the flood (the paced chunks computed between the first
  and the last publish of the flood, from the simulator's ``lateness_s``, the figures its
  ``diagnostics`` report as ``lateness_p99_ms``): p50 / p99 / max [ms], deadline misses;
  and the Commands it took (``commands_accepted`` and ``commands_rejected``);
- the recorder's lag behind the stream, from the bag: for ``commands``, record (receive)
  time minus the publish time in the stamp; for the state topics, record time minus the
  stamp [simulation time], less the smallest such difference of the run (the simulation is
  paced at 1.0, so this is the delay beyond the least-delayed message): max [s] per topic;
  and the largest gap between consecutive record times of ``articulator_state`` (200 Hz:
  5 ms when nothing stalls) [s];
- losses: flood Commands published and not in the bag (or not in order), and holes in
  the stamp grid (one publish period) of ``/clock`` and the state topics;
- as a same-run baseline of the machine's scheduling (a shared machine's other processes
  make chunks late too), the core alone (``Model.advance``, no ROS, no flood) paced the same
  way for ``--flood-s`` right after the run: its lateness p99 / max [ms].

Targets (issue 25): lateness p99 <= 5 ms, recorder lag <= 1 s, nothing lost.

Run::

    bench_flood                          # human-readable report
    bench_flood --json                   # exactly one JSON object on stdout
    bench_flood --rates-hz 10000 --flood-s 2
"""

import argparse
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.utilities import remove_ros_args
from vocaltract.errors import VocalTractError
from vocaltract.io.bag import read_bag
from vocaltract.physics.model import Model
from vocaltract_msgs.msg import Commands
from vocaltract_ros import bringup, topics
from vocaltract_ros.commander import QOS_DEPTH as COMMANDER_QOS_DEPTH
from vocaltract_ros.spin import init, report_failure

#: Targets (issue 25, part 5): lateness p99 during the flood [ms], the recorder's lag
#: behind the stream [s].
TARGET_LATENESS_P99_MS = 5.0
TARGET_RECORDER_LAG_S = 1.0
#: Default flood rates [Hz] and duration [s].
DEFAULT_RATES_HZ = (10000.0, 20000.0)
DEFAULT_FLOOD_S = 5.0
#: Publish rate of the paced simulator [Hz].
PACED_RATE_HZ = 200.0
#: The flood's commands alternate between these jaw_rotation values [SD] (valid).
FLOOD_VALUES = (0.5, -0.5)
#: Digits of the message number in header.frame_id (fixed, so that every message of the
#: flood has the same layout and is written into a serialised template).
FRAME_ID_DIGITS = 12
#: The publisher sleeps this long when it is ahead of its schedule [s].
PUBLISH_SLEEP_S = 0.0002
#: Longest wait for the simulator's and the recorder's subscriptions on commands, and for
#: every flood message to be acknowledged [s].
MATCH_TIMEOUT_S = 120.0
ACK_TIMEOUT_S = 120.0
#: Topics whose stamp grid is checked and whose lag is reported.
STATE_TOPICS = ('/clock', '/' + topics.ARTICULATOR_STATE, '/' + topics.MESH_STATE,
                '/' + topics.MUSCLE_STATE)


# -- the flood publisher (child process) -----------------------------------------------------

class _Templates:
    """Serialised flood Commands, numbered and stamped by writing into a template."""

    def __init__(self):
        self._templates = [bytearray(serialize_message(self.message(0, 0, value)))
                           for value in FLOOD_VALUES]
        zero = b'0' * FRAME_ID_DIGITS
        self._id_at = self._templates[0].index(zero)
        # CDR: 4 bytes of encapsulation, then header.stamp (int32 sec, uint32 nanosec)
        for k, stamp_ns in ((1, 1_234_567_890_123_456_789), (987_654_321, 5)):
            expected = self.message(k, stamp_ns, FLOOD_VALUES[k % 2])
            got = deserialize_message(self.serialised(k, stamp_ns), Commands)
            if got != expected:
                raise RuntimeError('the serialised Commands template does not decode as the '
                                   'message it stands for')

    @staticmethod
    def message(k, stamp_ns, value):
        msg = Commands(jaw_rotation=value)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.header.frame_id = f'{k:0{FRAME_ID_DIGITS}d}'
        return msg

    def serialised(self, k, stamp_ns):
        data = self._templates[k % 2]
        struct.pack_into('<iI', data, 4, *divmod(stamp_ns, 1_000_000_000))
        data[self._id_at:self._id_at + FRAME_ID_DIGITS] = b'%0*d' % (FRAME_ID_DIGITS, k)
        return bytes(data)


def publisher_main(args):
    """The flood publisher: waits for ``--subscribers`` subscriptions on commands, says
    ``ready`` on stdout, waits for a line on stdin, floods, says ``published``, waits for the
    acknowledgements and prints its figures as one JSON line."""
    init(args=['bench_flood_publisher'])
    node = rclpy.create_node('bench_flood_publisher')
    try:
        templates = _Templates()
        publisher = node.create_publisher(Commands, topics.COMMANDS, QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=args.qos_depth,
            reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + MATCH_TIMEOUT_S
        while publisher.get_subscription_count() < args.subscribers:
            if time.monotonic() > deadline:
                raise RuntimeError(f'fewer than {args.subscribers} subscriptions on '
                                   f'{publisher.topic_name} after {MATCH_TIMEOUT_S:g} s')
            time.sleep(0.01)
        print('ready', flush=True)
        sys.stdin.readline()
        total = round(args.rate_hz * args.flood_s)
        publish, now_ns, serialised = publisher.publish, time.time_ns, templates.serialised
        sent = 0
        first_ns = last_ns = time.time_ns()
        start = time.monotonic()
        while sent < total:
            due = min(int((time.monotonic() - start) * args.rate_hz) + 1, total)
            if sent >= due:
                time.sleep(PUBLISH_SLEEP_S)
                continue
            while sent < due:
                last_ns = now_ns()
                publish(serialised(sent, last_ns))
                if sent == 0:
                    first_ns = last_ns
                sent += 1
        print('published', flush=True)
        acked = publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        span = (last_ns - first_ns) * 1e-9
        print(json.dumps({'published': sent, 'first_publish_ns': first_ns,
                          'last_publish_ns': last_ns, 'span_s': span,
                          'achieved_hz': (sent - 1) / span if span > 0 else 0.0,
                          'acknowledged': bool(acked)}), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


class _FloodProcess:
    """The flood publisher as a child process (its own interpreter and core)."""

    def __init__(self, rate_hz, flood_s, qos_depth, subscribers):
        self._process = subprocess.Popen(
            [sys.executable, '-m', 'vocaltract_ros.bench_flood', '--publisher',
             '--rate-hz', repr(rate_hz), '--flood-s', repr(flood_s), '--qos-depth',
             str(qos_depth), '--subscribers', str(subscribers)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)

    def expect(self, word):
        """Wait for the child's next stdout line, which must be ``word`` (or its JSON)."""
        line = self._process.stdout.readline()
        if not line:
            raise RuntimeError(f'the flood publisher exited (status {self._process.wait()}) '
                               f'before saying {word}')
        if word == 'json':
            return json.loads(line)
        if line.strip() != word:
            raise RuntimeError(f'the flood publisher said {line.strip()!r}, not {word!r}')
        return None

    def go(self):
        self._process.stdin.write('go\n')
        self._process.stdin.flush()

    def close(self):
        if self._process.poll() is None:
            self._process.kill()
        self._process.wait()


# -- one flood run -------------------------------------------------------------------------

def _stamps_ns(data):
    if 'header.stamp.sec' in data.fields:
        sec, nsec = data['header.stamp.sec'], data['header.stamp.nanosec']
    else:
        sec, nsec = data['clock.sec'], data['clock.nanosec']
    return sec.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64)


def _bag_figures(bag, flood):
    """Losses and the recorder's lag from the bag ``bag`` of a run whose flood publisher
    reported ``flood``."""
    data = read_bag(bag)
    period_ns = round(1e9 / PACED_RATE_HZ)
    figures = {}
    offsets = {}
    for topic in STATE_TOPICS:
        d = data.get(topic)
        if d is None:
            figures[topic] = {'recorded': 0, 'grid_holes': None, 'lag_max_s': None}
            continue
        stamps = _stamps_ns(d)
        unique = np.unique(stamps)
        holes = int((unique[-1] - unique[0]) // period_ns + 1 - unique.size)
        offsets[topic] = d.log_time - stamps
        figures[topic] = {'recorded': len(d), 'grid_holes': holes,
                          'record_gap_max_s': float(np.diff(d.log_time).max() * 1e-9)
                          if len(d) > 1 else None}
    # the least-delayed state message of the run: its record time minus its stamp is the
    # wall time of simulation time 0 (paced at 1.0), plus the least transport delay
    base = min(int(o.min()) for o in offsets.values()) if offsets else 0
    for topic, o in offsets.items():
        figures[topic]['lag_max_s'] = float((o.max() - base) * 1e-9)
    commands = data.get('/' + topics.COMMANDS)
    numbers = np.array([], dtype=np.int64)
    lag = None
    if commands is not None:
        ids = commands['header.frame_id']
        numbered = np.array([len(i) == FRAME_ID_DIGITS and i.isdigit() for i in ids], bool)
        numbers = np.array([int(i) for i in ids[numbered]], dtype=np.int64)
        lag = (commands.log_time[numbered] - _stamps_ns(commands)[numbered]) * 1e-9
    in_order = bool(np.array_equal(numbers, np.arange(flood['published'])))
    figures['/' + topics.COMMANDS] = {
        'published': flood['published'], 'recorded': int(numbers.size),
        'lost': flood['published'] - int(np.unique(numbers).size),
        'in_order': in_order,
        'lag_p50_s': float(np.median(lag)) if lag is not None and lag.size else None,
        'lag_max_s': float(lag.max()) if lag is not None and lag.size else None}
    return figures


def core_paced_lateness_ms(model, steps_per_chunk, wall_s):
    """Lateness [ms] of each chunk of the core alone (no ROS) paced at 1.0 by the simulator's
    rule (compute a chunk, then sleep until it is due) for ``wall_s``."""
    state = model.rest_state()
    lam = np.tile(model.rest_lengths() - 0.002, (steps_per_chunk, 1))
    state, _ = model.advance(state, lam)
    period = steps_per_chunk * model.dt
    late = []
    anchor = time.monotonic()
    for k in range(max(int(round(wall_s / period)), 1)):
        state, _ = model.advance(state, lam)
        due = anchor + (k + 1) * period
        now = time.monotonic()
        late.append(now - due)
        if now < due:
            time.sleep(due - now)
    return np.asarray(late) * 1e3


def flood_run(args, model, rate_hz):
    """One rate: compose, flood, read the bag; returns its figures."""
    tmp = tempfile.mkdtemp(prefix='bench_flood-')
    bag = Path(args.output) / f'flood_{rate_hz:g}hz' if args.output else Path(tmp) / 'bag'
    extra = [Parameter('real_time_factor', value=1.0),
             Parameter('publish_rate_hz', value=PACED_RATE_HZ)]
    opts = bringup.options(no_commander=True, no_fitter=True, output=str(bag),
                           no_acoustics=not args.acoustics)
    composed = bringup.Bringup(opts, model=model, simulator_parameters=extra)
    sim = composed.simulator
    if sim.basis is None:
        composed.destroy()
        raise RuntimeError(f'the simulator has no command basis ({sim.basis_problem}): '
                           f'the flood of Commands would be rejected')
    flood = _FloodProcess(rate_hz, args.flood_s, args.qos_depth, subscribers=2)
    try:
        composed.start()
        flood.expect('ready')
        time.sleep(args.before_s)
        before = sim.statistics()
        flood.go()
        flood.expect('published')
        during = sim.statistics()
        figures = flood.expect('json')
        time.sleep(args.after_s)
        lateness = sim.lateness_s()
        summary = composed.finish()
    finally:
        flood.close()
        composed.destroy()
    baseline_ms = core_paced_lateness_ms(model, round(1.0 / (PACED_RATE_HZ * model.dt)),
                                         args.flood_s)
    try:
        late_ms = lateness[before['paced_chunks']:during['paced_chunks']] * 1e3
        stats = summary['simulator']
        bag_figures = _bag_figures(bag, figures)
    finally:
        if not args.output:
            shutil.rmtree(tmp, ignore_errors=True)
    lags = [v['lag_max_s'] for v in bag_figures.values() if v.get('lag_max_s') is not None]
    lost = bag_figures['/' + topics.COMMANDS]['lost'] + sum(
        bag_figures[t]['grid_holes'] or 0 for t in STATE_TOPICS) + sum(
        bag_figures[t]['recorded'] == 0 for t in STATE_TOPICS)
    return {
        'rate_hz': rate_hz,
        'flood': figures,
        'simulation_time_s': summary['simulation_time_s'],
        'wall_time_s': summary['wall_time_s'],
        'flood_chunks': int(late_ms.size),
        'lateness_ms': {'p50': float(np.percentile(late_ms, 50)),
                        'p99': float(np.percentile(late_ms, 99)),
                        'max': float(late_ms.max())} if late_ms.size else None,
        'deadline_misses_during_flood': during['deadline_misses'] - before['deadline_misses'],
        'core_paced_lateness_ms': {'p99': float(np.percentile(baseline_ms, 99)),
                                   'max': float(baseline_ms.max())},
        'commands_accepted': stats['commands_accepted'],
        'commands_rejected': stats['commands_rejected'],
        'bag_complete': summary['bag_complete'],
        'messages': bag_figures,
        'recorder_lag_max_s': max(lags) if lags else None,
        'articulator_state_record_gap_max_s':
            bag_figures['/' + topics.ARTICULATOR_STATE].get('record_gap_max_s'),
        'messages_lost_total': int(lost),
    }


def _met(r):
    return bool(r['lateness_ms'] is not None
                and r['lateness_ms']['p99'] <= TARGET_LATENESS_P99_MS
                and r['recorder_lag_max_s'] is not None
                and r['recorder_lag_max_s'] <= TARGET_RECORDER_LAG_S
                and r['messages_lost_total'] == 0
                and r['messages']['/' + topics.COMMANDS]['in_order'])


def _report(result):
    lines = []
    for r in result['runs']:
        f, late = r['flood'], r['lateness_ms']
        lines += [
            f'bench_flood at {r["rate_hz"]:g} Hz: {f["published"]} Commands in '
            f'{f["span_s"]:.2f} s = {f["achieved_hz"]:.0f} Hz achieved (acknowledged: '
            f'{str(f["acknowledged"]).lower()}); {r["simulation_time_s"]:.2f} s simulated in '
            f'{r["wall_time_s"]:.2f} s wall',
            '  simulator lateness during the flood (' + (
                f'{r["flood_chunks"]} chunks): p50 {late["p50"]:.2f} ms, p99 '
                f'{late["p99"]:.2f} ms, max {late["max"]:.2f} ms; deadline misses '
                f'{r["deadline_misses_during_flood"]}' if late else 'no paced chunks') +
            f'; commands accepted {r["commands_accepted"]}, rejected '
            f'{r["commands_rejected"]}',
            f'  same-run baseline, the core alone paced the same way right after (no ROS, '
            f'no flood): lateness p99 {r["core_paced_lateness_ms"]["p99"]:.2f} ms, max '
            f'{r["core_paced_lateness_ms"]["max"]:.2f} ms',
            f'  recorder lag behind the stream: max {r["recorder_lag_max_s"]:.3f} s; '
            f'articulator_state largest record-time gap '
            f'{r["articulator_state_record_gap_max_s"]:.3f} s',
        ]
        for topic, v in r['messages'].items():
            if topic == '/' + topics.COMMANDS:
                lines.append(f'    {topic:20s} published {v["published"]:7d} recorded '
                             f'{v["recorded"]:7d} lost {v["lost"]} in order '
                             f'{str(v["in_order"]).lower()} lag p50 '
                             f'{v["lag_p50_s"] or 0:.4f} s max {v["lag_max_s"] or 0:.3f} s')
            else:
                lines.append(f'    {topic:20s} recorded {v["recorded"]:7d} grid holes '
                             f'{v["grid_holes"]} lag max {v["lag_max_s"] or 0:.3f} s '
                             f'record gap max {v["record_gap_max_s"] or 0:.3f} s')
        lines.append(f'  messages lost: {r["messages_lost_total"]}; targets (lateness p99 <= '
                     f'{TARGET_LATENESS_P99_MS:g} ms, recorder lag <= '
                     f'{TARGET_RECORDER_LAG_S:g} s, nothing lost): '
                     f'{"met" if _met(r) else "NOT met"}')
    return '\n'.join(lines)


def _parse_args(argv):
    parser = argparse.ArgumentParser(prog='bench_flood', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--rates-hz', type=float, nargs='+', default=list(DEFAULT_RATES_HZ),
                        help='flood rates, a run each [Hz] (default 10000 20000)')
    parser.add_argument('--flood-s', type=float, default=DEFAULT_FLOOD_S,
                        help=f'duration of each flood [s of wall time] (default '
                             f'{DEFAULT_FLOOD_S:g})')
    parser.add_argument('--before-s', type=float, default=1.0,
                        help='quiet simulation before the flood [s of wall time] (default 1)')
    parser.add_argument('--after-s', type=float, default=1.0,
                        help='simulation after the flood [s of wall time] (default 1)')
    parser.add_argument('--qos-depth', type=int, default=COMMANDER_QOS_DEPTH,
                        help=f'history depth of the flood publisher (reliable, keep last) '
                             f'[messages] (default {COMMANDER_QOS_DEPTH}, the commander\'s)')
    parser.add_argument('--acoustics', action='store_true',
                        help='run the acoustics node too (a child process, as in bringup)')
    parser.add_argument('--output', help='keep the bags in this folder (one per rate)')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID if set, else '
                             'a random one in 1..101)')
    parser.add_argument('--json', action='store_true',
                        help='print exactly one JSON object on stdout, nothing else')
    # the flood publisher child (internal)
    parser.add_argument('--publisher', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--rate-hz', type=float, help=argparse.SUPPRESS)
    parser.add_argument('--subscribers', type=int, default=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    rates = [args.rate_hz] if args.publisher else args.rates_hz
    if any(r is None or r <= 0 for r in rates):
        parser.error('every flood rate must be > 0 Hz')
    for name in ('flood_s',):
        if getattr(args, name) <= 0:
            parser.error(f'--{name.replace("_", "-")} must be > 0 s')
    for name in ('before_s', 'after_s'):
        if getattr(args, name) < 0:
            parser.error(f'--{name.replace("_", "-")} must be >= 0 s')
    if args.qos_depth < 1:
        parser.error('--qos-depth must be >= 1')
    return args


def main(args=None):
    """Console script; exit status 0 if every run completed with a complete bag."""
    argv = sys.argv if args is None else list(args)
    options = _parse_args(remove_ros_args(argv)[1:])
    if options.publisher:
        return publisher_main(options)
    print(f'bench_flood: ROS_DOMAIN_ID={bringup.choose_domain(options.domain_id)}',
          file=sys.stderr)
    try:
        init(args=[argv[0], *bringup.params_file_args(bringup.check_config_dir(None)), '--',
                   *argv[1:]])
        model = Model.from_config()
        runs = [flood_run(options, model, rate) for rate in options.rates_hz]
    except (RuntimeError, VocalTractError) as err:
        report_failure(err)
        return 2
    finally:
        rclpy.try_shutdown()
    result = {'ros_domain_id': int(os.environ['ROS_DOMAIN_ID']), 'runs': runs,
              'targets_met': {f'{r["rate_hz"]:g}_hz': _met(r) for r in runs}}
    print(json.dumps(result) if options.json else _report(result), flush=True)
    return 0 if all(r['bag_complete'] for r in runs) else 1


if __name__ == '__main__':
    sys.exit(main())
