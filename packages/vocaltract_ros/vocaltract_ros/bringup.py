"""Bringup: simulator, commander, fitter, acoustics and recorder from one command (no ``ros2
launch``).

The simulator, commander and fitter share one rclpy context, each node spinning in an
executor and a thread of its own (:class:`vocaltract_ros.spin.NodeExecutors`), and the
heap made at start is frozen (:func:`vocaltract_ros.spin.freeze_heap`): in one shared
executor the simulator's input waited for the other nodes' callbacks, and a full garbage
collection of the start-up objects held the interpreter lock for 70-300 ms;
the recorder runs as a child process (:mod:`vocaltract_ros.recorder_process`: composed, its
callbacks and writer share the interpreter lock and garbage collector with the simulation
and make chunks late; ``--recorder-in-process`` composes it anyway). Their parameters come from
the YAML files of ``--config-dir`` (default: the installed ``share/vocaltract_ros/config``,
made from the repository's ``config/``: ``simulator.yaml``, ``commander.yaml``,
``recorder.yaml``, ``fitter.yaml``, ``acoustics.yaml`` when present), passed to rclpy as
``--params-file``
arguments, so a file's
``<node name>: ros__parameters:`` section applies to that node exactly as with ``ros2 run
... --params-file``; ``--ros-args`` given on the command line come after them and win.
On top of the files, bringup sets:

- simulator ``start_paused:=true``: the simulation starts once the recorder has subscribed
  to the state topics (or after ``--record-wait-s``), so the bag holds the run from its
  first state;
- commander ``use_sim_time:=true``: the trajectory is played in simulation time (it stands
  still when the simulation is paused);
- the options below (trajectory, real-time factor, bag folder, command basis).

Ending: SIGINT or SIGTERM, or ``--duration-s`` seconds of simulation time, or (with
``--stop-after-trajectory``) the end of the commander's trajectory. Then the simulation
stops, the recorder takes the last messages (every state published is acknowledged by its
reader, and the recorder drains before it finishes; at most ``DRAIN_S``), finishes its bag
(``metadata.yaml``, MCAP summary), and the process exits 0 (1 if the recorder failed or its
bag is incomplete, or a node could not start, with the reason on stderr: ``bringup: error:
...`` naming the recorder's exit status and the bag check). A terminal's Ctrl-C reaches the
recorder child both through the process group and from bringup: the child ignores the
second (``vocaltract_ros.recorder.ignore_further_signals``). A one-line JSON
summary goes to stdout at the end (and to
``--summary FILE``): simulation time, wall time, achieved real-time factor, the simulator's
counters and the messages recorded per topic.

The fitter (``vocaltract_ros.fitter``, service ``fit_frame`` and the ``observed_frame`` ->
``fitted_frame`` stream) is composed when that module is installed; ``--no-fitter``,
``--no-recorder`` and ``--no-commander`` leave a node out. The acoustics node
(:mod:`vocaltract_ros.acoustics`: ``formants``, ``audio`` and ``tract_markers`` from the
simulator's states, the commander's ``voice``) runs too, as a child process like the
recorder (:mod:`vocaltract_ros.acoustics_process`; ``--acoustics-in-process`` composes it);
the simulation starts once it has subscribed to the states, and at the end bringup waits
until it has taken every state (at most ``ACOUSTICS_DRAIN_S``) before the recorder finishes.
``--no-acoustics`` leaves it out: no sound. ``--fit-to-lambda`` adds the
bridge (:mod:`vocaltract_ros.fit_bridge`) that feeds each fit of the stream to the
simulator's raw-lambda input, so that a streamed or recorded contour sequence moves the
model (use it with ``--no-commander``, or the raw lambda overrides the commands while the
fits arrive).

Run::

    bringup --trajectory vowels --stop-after-trajectory --output runs/demo/bag
    bringup --ros-args -p simulator:real_time_factor:=0.5   # ROS arguments as usual
"""

import argparse
import importlib
import json
import os
import random
import signal
import sys
import threading
import time
from pathlib import Path

import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from std_srvs.srv import Trigger
from vocaltract.errors import VocalTractError
from vocaltract_ros import share, topics
from vocaltract_ros.acoustics_process import AcousticsProcess
from vocaltract_ros.recorder_process import RecorderProcess
from vocaltract_ros.spin import freeze_heap, init, NodeExecutors, report_failure
import yaml

#: Parameter files read from the config folder, in this order (missing ones are skipped,
#: except the simulator's).
CONFIG_FILES = ('simulator.yaml', 'commander.yaml', 'recorder.yaml', 'fitter.yaml',
                'acoustics.yaml')
#: After the simulation stopped, the recorder gets until it has written every state the
#: simulator published, or until its counts stood still for DRAIN_QUIET_S, at most DRAIN_S
#: [s of wall time].
DRAIN_S = 10.0
DRAIN_QUIET_S = 1.0
#: After the simulation stopped, the acoustics node gets until it has accounted for every
#: state, or until its count stood still for DRAIN_QUIET_S, at most ACOUSTICS_DRAIN_S [s of
#: wall time]: its subscriptions hold 20 s of states, which a node short of CPU (niced, see
#: vocaltract_ros.acoustics_process) may still have to work through.
ACOUSTICS_DRAIN_S = 30.0
#: Margin after the end of the trajectory before --stop-after-trajectory stops [s, sim].
TRAJECTORY_MARGIN_S = 0.25
#: Default longest wait for the recorder's subscriptions before the simulation starts [s].
DEFAULT_RECORD_WAIT_S = 10.0
#: Longest wait for the acoustics child to answer at all [s], beyond ``--record-wait-s``: it
#: is started after the simulator's model is built, and on a cold numba cache (a fresh clone,
#: a changed source) it compiles its own kernels first.
ACOUSTICS_START_S = 180.0
#: Executor threads of the fitter (its service, its stream and its diagnostics have callback
#: groups of their own: a fit requested through the service does not hold up the stream).
FITTER_THREADS = 3
#: Period of the main thread's checks (signals, duration, recorder errors) [s].
POLL_S = 0.02
#: Topics that must be subscribed by the recorder before the simulation starts.
STATE_TOPICS = (topics.CLOCK, topics.ARTICULATOR_STATE, topics.MESH_STATE,
                topics.MUSCLE_STATE)


class BringupError(VocalTractError):
    """Bringup cannot start (bad options or a node refused its parameters)."""


def options(**values):
    """Bringup options (as from the command line) with the given values, for other code."""
    args = _parse_args([])
    args.ros_args = []
    for name, value in values.items():
        if not hasattr(args, name):
            raise TypeError(f'no bringup option {name!r}')
        setattr(args, name, value)
    return args


def _parse_args(argv):
    parser = argparse.ArgumentParser(prog='bringup', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--config-dir', type=Path,
                        help='folder of the parameter files (default: the installed '
                             'share/vocaltract_ros/config)')
    parser.add_argument('--trajectory',
                        help='commander trajectory (name in share/vocaltract_ros/trajectories '
                             'or a path); default: commander.yaml')
    parser.add_argument('--real-time-factor', type=float,
                        help='simulator real_time_factor [1]; default: simulator.yaml')
    parser.add_argument('--basis-file', help='simulator basis_file (command basis YAML)')
    parser.add_argument('--output', help='recorder bag folder; default: recorder.yaml')
    parser.add_argument('--duration-s', type=float, default=0.0,
                        help='stop after this much simulation time [s]; 0 = run until '
                             'SIGINT/SIGTERM (default)')
    parser.add_argument('--stop-after-trajectory', action='store_true',
                        help='stop when the commander\'s trajectory has been played once')
    parser.add_argument('--record-wait-s', type=float, default=DEFAULT_RECORD_WAIT_S,
                        help='longest wait for the recorder to subscribe before the '
                             f'simulation starts [s] (default {DEFAULT_RECORD_WAIT_S:g})')
    parser.add_argument('--require-commands', action='store_true',
                        help='refuse to start when the simulator has no command basis')
    parser.add_argument('--no-recorder', action='store_true', help='do not record')
    parser.add_argument('--recorder-in-process', action='store_true',
                        help='compose the recorder in this process instead of running it as '
                             'a child process (it then shares the interpreter with the '
                             'simulation: late chunks, see vocaltract_ros.recorder_process)')
    parser.add_argument('--no-commander', action='store_true', help='no commander')
    parser.add_argument('--no-fitter', action='store_true', help='no fitter')
    parser.add_argument('--no-acoustics', action='store_true',
                        help='no acoustics node (no formants, audio or tract markers)')
    parser.add_argument('--acoustics-in-process', action='store_true',
                        help='compose the acoustics node in this process instead of running '
                             'it as a child process (it then shares the interpreter with the '
                             'simulation: late chunks, see vocaltract_ros.acoustics_process)')
    parser.add_argument('--fit-to-lambda', action='store_true',
                        help='also compose fit_to_lambda: each fit of the fitter\'s '
                             'observed_frame stream drives the simulator\'s raw lambda')
    parser.add_argument('--summary', type=Path, help='also write the JSON summary here')
    args = parser.parse_args(argv)
    if args.duration_s < 0:
        parser.error(f'--duration-s must be >= 0 s, got {args.duration_s:g}')
    if args.real_time_factor is not None and args.real_time_factor < 0:
        parser.error(f'--real-time-factor must be >= 0, got {args.real_time_factor:g}')
    if args.stop_after_trajectory and args.no_commander:
        parser.error('--stop-after-trajectory needs the commander')
    if args.fit_to_lambda and args.no_fitter:
        parser.error('--fit-to-lambda needs the fitter')
    return args


def check_config_dir(config_dir):
    """The parameter folder (``--config-dir``, default the installed one), every file of
    :data:`CONFIG_FILES` in it parsed; :class:`BringupError` naming the file if it cannot be
    read (the simulator's is required)."""
    config_dir = Path(config_dir) if config_dir is not None else share.config_dir()
    for name in CONFIG_FILES:
        path = config_dir / name
        if not path.exists() and name != 'simulator.yaml':
            continue
        try:
            text = path.read_text()
            yaml.safe_load(text)
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
            raise BringupError(f'cannot read the parameter file {path} '
                               f'({" ".join(str(err).split())}); --config-dir names the '
                               f'folder of {", ".join(CONFIG_FILES)}') from err
    return config_dir


def choose_domain(domain_id=None):
    """Set ``ROS_DOMAIN_ID``: ``domain_id`` if given, else keep the environment's, else a
    random one in 1..101 so that other ROS 2 processes on this host do not mix in. Returns it.
    """
    if domain_id is not None:
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    elif 'ROS_DOMAIN_ID' not in os.environ:
        os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 101))
    return os.environ['ROS_DOMAIN_ID']


def params_file_args(config_dir):
    """``--ros-args --params-file FILE ...`` for the parameter files present in the folder."""
    args = ['--ros-args']
    for name in CONFIG_FILES:
        path = Path(config_dir) / name
        if path.is_file():
            args += ['--params-file', str(path)]
    return args


def fitter_class():
    """The fitter node class, or None if ``vocaltract_ros.fitter`` is not installed."""
    try:
        module = importlib.import_module('vocaltract_ros.fitter')
    except ModuleNotFoundError as err:
        if err.name != 'vocaltract_ros.fitter':
            raise  # the fitter exists but one of its imports is missing: say so
        return None
    return module.Fitter


class Bringup:
    """The composed nodes and their executor (see the module docstring).

    Parameters
    ----------
    options : argparse.Namespace
        From :func:`_parse_args`.
    context : rclpy.context.Context, optional
        An initialised context (default: the global one).
    model : vocaltract.physics.model.Model, optional
        Model handed to the simulator (tests and benchmarks share one).
    simulator_parameters, commander_parameters : list of rclpy.parameter.Parameter, optional
        More parameter overrides of the simulator and the commander (they win over the
        options).
    """

    def __init__(self, options, context=None, model=None, simulator_parameters=(),
                 commander_parameters=()):
        # Imported here so that `bringup --help` answers without loading the model.
        from vocaltract_ros.commander import Commander
        from vocaltract_ros.recorder import Recorder
        from vocaltract_ros.simulator import Simulator

        self.options = options
        self.nodes = []
        self.simulator = self.commander = self.recorder = self.fitter = None
        self.acoustics = None
        self.bridge = None
        self._ready_client = None
        self._executors = NodeExecutors(context=context, name='bringup')
        kwargs = {} if context is None else {'context': context}
        if options.require_commands and not any('basis_file' in a for a in sys.argv):
            # Fail before the model is built (a minute of numba compilation on a cold cache);
            # a basis_file given as a ROS argument is left to the simulator's own check.
            from vocaltract.control.commands import load_basis
            from vocaltract.errors import ConfigError
            try:
                load_basis(options.basis_file or None)
            except ConfigError as err:
                message = f'the commands cannot be played without the command basis ({err})'
                rclpy.logging.get_logger('bringup').error(message)
                raise BringupError(message) from err
        try:
            sim = [Parameter('start_paused', value=True)]
            if options.real_time_factor is not None:
                sim.append(Parameter('real_time_factor', value=float(options.real_time_factor)))
            if options.basis_file:
                sim.append(Parameter('basis_file', value=options.basis_file))
            sim += list(simulator_parameters)
            self.simulator = self._add(Simulator(model=model, parameter_overrides=sim,
                                                 **kwargs))
            if options.require_commands and self.simulator.basis is None:
                message = (f'the commands cannot be played without the command basis '
                           f'({self.simulator.basis_problem})')
                self.simulator.get_logger().error(message)
                raise BringupError(message)
            if not options.no_commander:
                com = [Parameter('use_sim_time', value=True)]
                if options.trajectory:
                    com.append(Parameter('trajectory', value=options.trajectory))
                com += list(commander_parameters)
                self.commander = self._add(Commander(parameter_overrides=com, **kwargs))
            if not options.no_fitter:
                fitter = fitter_class()
                if fitter is None:
                    self.simulator.get_logger().warning(
                        'vocaltract_ros.fitter is not installed: running without the fitter')
                else:
                    self.fitter = self._add(fitter(**kwargs), threads=FITTER_THREADS)
                    if getattr(options, 'fit_to_lambda', False):
                        from .fit_bridge import FitToLambda
                        self.bridge = self._add(FitToLambda(**kwargs))
            if not options.no_acoustics and options.acoustics_in_process:
                from vocaltract_ros.acoustics import Acoustics
                self.acoustics = self._add(Acoustics(
                    geometry=None if model is None else model.geometry, **kwargs))
            elif not options.no_acoustics:
                params = check_config_dir(options.config_dir) / 'acoustics.yaml'
                self.acoustics = AcousticsProcess(params if params.is_file() else None,
                                                  options.ros_args)
            if not options.no_recorder and options.recorder_in_process:
                rec = [] if not options.output else [Parameter('output', value=options.output)]
                self.recorder = self._add(Recorder(parameter_overrides=rec, **kwargs))
            elif not options.no_recorder:
                params = check_config_dir(options.config_dir) / 'recorder.yaml'
                self.recorder = RecorderProcess(params if params.is_file() else None,
                                                options.output, options.ros_args)
        except VocalTractError as err:  # each node has logged why it refused to start
            self.destroy()
            raise BringupError(str(err)) from err

    def _add(self, node, threads=1):
        self.nodes.append(node)
        self._executors.add_node(node, threads)
        return node

    def start(self):
        """Spin the nodes' executors; start the simulation once the recorder and the
        acoustics node listen."""
        freeze_heap()
        self._executors.start()
        started = time.monotonic()
        deadline = started + self.options.record_wait_s
        told = False
        # Matched (DDS, seen by the publishers) and, in process, on the recorder's list.
        while not (self._acoustics_listens() and (
                self.recorder is None or (self.simulator.state_subscriptions_matched() >= 1
                                          and self._recorder_listens()))):
            for name, child in (('recorder', self.recorder), ('acoustics node', self.acoustics)):
                if getattr(child, 'error', ''):
                    raise BringupError(f'the {name} could not start: {child.error}')
            now = time.monotonic()
            if now > deadline and isinstance(self.acoustics, AcousticsProcess) and \
                    self._acoustics_statistics() is None and now < started + ACOUSTICS_START_S:
                if not told:   # the child is still starting (compiling): wait for it
                    self.simulator.get_logger().info(
                        'waiting for the acoustics node to start (it compiles its kernels on '
                        'a cold cache)')
                    told = True
            elif now > deadline:
                self.simulator.get_logger().warning(
                    f'the recorder or the acoustics node has not subscribed to every state '
                    f'topic after {self.options.record_wait_s:g} s: starting the simulation '
                    f'anyway')
                break
            time.sleep(POLL_S)
        self._wall_start = time.monotonic()
        self.simulator.resume()
        self.simulator.get_logger().info(
            f'bringup running: {", ".join(n.get_name() for n in self.nodes)}'
            + (f'; stopping at {self.stop_time_ns() * 1e-9:g} s of simulation time'
               if self.stop_time_ns() is not None else '; SIGINT or SIGTERM ends'))

    def _acoustics_statistics(self):
        """The acoustics node's counters (Acoustics.statistics, with ``matched``), None
        without it or while its child process does not answer."""
        if self.acoustics is None:
            return None
        if isinstance(self.acoustics, AcousticsProcess):
            return self.acoustics.statistics(self.simulator)
        return dict(self.acoustics.statistics(),
                    matched=self.acoustics.state_publishers_matched(),
                    output_matched=self.acoustics.output_subscriptions_matched())

    def _acoustics_listens(self):
        """No acoustics node, or its state subscriptions have matched the simulator's and,
        with a recorder, its formants and audio have a subscription (the recorder finds
        topics on a timer: the first second of formants was missing from a bag when the
        simulation started as soon as the recorder had the state topics)."""
        if self.acoustics is None:
            return True
        stats = self._acoustics_statistics()
        return stats is not None and stats['matched'] >= 1 and (
            self.recorder is None or stats['output_matched'] >= 1)

    def _recorder_listens(self):
        """The recorder has subscribed to the state topics and matched their publishers on
        its side: composed, from its own list; a child process, from its ``~/ready``."""
        if self.options.recorder_in_process:
            wanted = {self.recorder.resolve_topic_name(t) for t in STATE_TOPICS}
            return wanted <= set(self.recorder.subscribed_topics)
        if self._ready_client is None:
            self._ready_client = self.simulator.create_client(Trigger, '/recorder/ready')
        if not self._ready_client.service_is_ready():
            return False
        future = self._ready_client.call_async(Trigger.Request())
        deadline = time.monotonic() + 2.0
        while not future.done() and time.monotonic() < deadline:
            time.sleep(POLL_S / 4)
        return future.done() and future.result().success

    def stop_time_ns(self):
        """Simulation time at which to stop [ns], or None (until a signal)."""
        ends = []
        if self.options.duration_s > 0:
            ends.append(self.options.duration_s)
        if self.options.stop_after_trajectory:
            ends.append(self.commander.trajectory.duration_s + TRAJECTORY_MARGIN_S)
        return round(min(ends) * 1e9) if ends else None

    def run(self, stop_event):
        """Run until ``stop_event``, the stop time or a recorder error; returns why."""
        end_ns = self.stop_time_ns()
        while not stop_event.is_set():
            if end_ns is not None and self.simulator.simulation_time_ns >= end_ns:
                return f'{end_ns * 1e-9:g} s of simulation time'
            if self.recorder is not None and self.recorder.error:
                return f'recorder error: {self.recorder.error}'
            if isinstance(self.acoustics, AcousticsProcess) and self.acoustics.error:
                return f'acoustics error: {self.acoustics.error}'
            if not self._executors.is_alive():
                return 'an executor stopped'
            stop_event.wait(POLL_S)
        return 'signal'

    def finish(self):
        """Stop the simulation, let the recorder drain and finish its bag; the summary."""
        self.simulator.stop()   # it publishes what it has queued first
        wall = time.monotonic() - getattr(self, '_wall_start', time.monotonic())
        sim_s = self.simulator.simulation_time_ns * 1e-9
        stats = self.simulator.statistics()
        complete = True
        problem = ''
        counts = {}
        sound = None
        if self.acoustics is not None:
            sound = self._wait_for_acoustics(stats['publishes'])
        if self.recorder is not None:
            if self.options.recorder_in_process:
                self._drain(stats['publishes'], sound)
            else:   # delivered to the child's reader; it drains what it has not taken
                self.simulator.wait_for_all_acked(DRAIN_S)
                if self.acoustics is not None and \
                        not isinstance(self.acoustics, AcousticsProcess):
                    self.acoustics.wait_for_all_acked(DRAIN_S)
            complete = self.recorder.finish()
            problem = getattr(self.recorder, 'problem', '') or (
                '' if complete else f'the bag is incomplete: {self.recorder.error}')
            counts = self.recorder.message_counts()
        if isinstance(self.acoustics, AcousticsProcess):
            self.acoustics.finish()
        return {
            'simulation_time_s': sim_s,
            'wall_time_s': wall,
            'real_time_factor_achieved': sim_s / wall if wall > 0 else 0.0,
            'real_time_factor_target': self.simulator.get_parameter('real_time_factor').value,
            'simulator': stats,
            'input_source': self.simulator.input_source,
            'command_basis': None if self.simulator.basis is None else
            self.simulator.get_parameter('basis_file').value or 'default',
            'trajectory': None if self.commander is None else self.commander.trajectory.name,
            'fitter': self.fitter is not None,
            'acoustics': sound,
            'fit_to_lambda': None if self.bridge is None else self.bridge.statistics(),
            'bag': None if self.recorder is None else str(self.recorder.bag_path),
            'bag_complete': complete,
            'recorder_problem': problem,
            'recorded': counts,
        }

    def _wait_for_acoustics(self, published):
        """Wait until the acoustics node has accounted for the ``published`` states (taken,
        unpaired or missed: formants and audio of the whole run), or its count stood still
        for DRAIN_QUIET_S, at most ACOUSTICS_DRAIN_S [s of wall time]; returns its last
        counters (None if it never answered)."""
        start = last_change = time.monotonic()
        last = stats = None
        while time.monotonic() - start < ACOUSTICS_DRAIN_S:
            previous, stats = stats, self._acoustics_statistics()
            taken = None if stats is None else \
                stats['states'] + stats['unpaired'] + stats['states_missed']
            if taken is not None and taken >= published:
                break
            if taken != last:
                last, last_change = taken, time.monotonic()
            elif stats is not previous and time.monotonic() - last_change > DRAIN_QUIET_S:
                break   # a new answer, and still no new state for DRAIN_QUIET_S
            time.sleep(POLL_S)
        return stats

    def _drain(self, published, sound=None):
        """Wait until the recorder has written the ``published`` states and the acoustics
        node's formants (its counters ``sound``) (module docstring)."""
        wanted = [self.recorder.resolve_topic_name(t) for t in STATE_TOPICS]
        formants = self.recorder.resolve_topic_name(topics.FORMANTS)
        start = last_change = time.monotonic()
        last = None
        while time.monotonic() - start < DRAIN_S:
            counts = self.recorder.message_counts()
            if all(counts.get(t, 0) >= published for t in wanted) and (
                    sound is None or counts.get(formants, 0) >= sound['formants']):
                return
            if counts != last:
                last, last_change = counts, time.monotonic()
            elif time.monotonic() - last_change > DRAIN_QUIET_S:
                return
            time.sleep(POLL_S)

    def destroy(self):
        """Shut the executors down and destroy the nodes (the recorder finishes its bag)."""
        self._executors.stop()
        for node in reversed(self.nodes):
            node.destroy_node()
        self.nodes = []
        for child in (self.recorder, self.acoustics):
            if isinstance(child, (RecorderProcess, AcousticsProcess)):
                child.destroy_node()


def _ros_args(argv):
    """The ``--ros-args ... [--]`` part of the command line (passed on to a child process)."""
    if '--ros-args' not in argv:
        return []
    rest = argv[argv.index('--ros-args') + 1:]
    return rest[:rest.index('--')] if '--' in rest else rest


def main(args=None):
    """Console script; returns the exit status (0: clean end with a complete bag)."""
    argv = sys.argv if args is None else list(args)
    options = _parse_args(remove_ros_args(argv)[1:])
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    # Own handlers instead of rclpy's: the nodes are stopped in order and the bag finished
    # before the context shuts down.
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    status = 1
    bringup = None
    try:
        options.config_dir = check_config_dir(options.config_dir)
        options.ros_args = _ros_args(argv)
        # The config files first, then the command line's own --ros-args (later ones win).
        ros_args = [argv[0], *params_file_args(options.config_dir), '--', *argv[1:]]
        init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
        bringup = Bringup(options)
        bringup.start()
        why = bringup.run(stop)
        log = bringup.simulator.get_logger()
        log.info(f'stopping ({why})')
        summary = bringup.finish()
        summary['stopped_by'] = why
        status = 0 if summary['bag_complete'] else 1
        text = json.dumps(summary)
        if options.summary is not None:
            options.summary.parent.mkdir(parents=True, exist_ok=True)
            options.summary.write_text(text + '\n')
        print(text, flush=True)
        if not summary['bag_complete']:
            report_failure(f'recording to {summary["bag"]} failed: {summary["recorder_problem"]}')
    except VocalTractError as err:   # a node could not start (BringupError), a bad file, ...
        report_failure(err)
    finally:
        if bringup is not None:
            bringup.destroy()
        rclpy.try_shutdown()
        # A signal from here on (a second Ctrl-C) must not turn the status into a death by
        # signal: the interpreter's exit resets Python handlers to the default action.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    return status


if __name__ == '__main__':
    sys.exit(main())
