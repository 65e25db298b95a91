"""Sec. II D through the node suite: play each test trajectory, record one bag per trial.

For every trial of ``config/experiments.yaml`` (``dynamics``: commands x frequencies x
amplitudes x cocontraction levels; ``--quick`` the reduced set) the simulator, commander and
recorder are composed in this process (:class:`vocaltract_ros.bringup.Bringup`, one shared
:class:`vocaltract.physics.model.Model`) and run once:

- simulator: ``start_configuration:=neutral`` (static equilibrium at the basis mean lambda),
  ``real_time_factor`` (``dynamics.ros.real_time_factor``, 1 = real time; 0, free-run,
  starves the commander and the recorder on a loaded 2-core machine, see
  ``config/experiments.yaml``), starts paused until the recorder listens;
- simulator and commander in step: the commander publishes its ``dynamics.ros
  .commander_rate_hz`` grid ``commander_lead_s`` ahead, stamped (``lead_s``), and the
  simulator applies each sample from its stamp (``command_timing:=stamp``) and waits for it
  when it is late (``command_wait_s``), so the input is the trajectory sampled on that grid
  however the load delays the commander's ticks;
- commander: ``use_sim_time:=true``, ``trajectory:=sec2d_<command>_<f>hz_<a>sd``,
  ``cocontraction_override:=<level>`` and ``start_delay_s:=settle_s``: during the delay it
  publishes the trajectory's initial values (neutral commands at the trial's cocontraction),
  so the system settles at the trial's cocontraction before the signal starts;
- recorder: ``output:=OUT/<trial name>``; stopped after ``settle_s + trajectory duration +
  margin_s`` seconds of simulation time (``--quick``: ``dynamics.duration_s`` of the
  trajectory instead of all of it).

Layout (documented choice: one bag per trial, so a trial can be replayed, inspected or
re-recorded alone)::

    OUT/trials.yaml        index: per trial its parameters, bag folder and origin_sim_s
    OUT/<trial name>/      a rosbag2 MCAP bag (metadata.yaml + .mcap)

The run uses a ROS domain of its own (``--domain-id``; default ``ROS_DOMAIN_ID`` if set, else
a random one): in a shared domain the recorder also records other simulators on the machine
(seen: bags with two interleaved state streams). After each trial the simulation stops and
the recorder writes every state message that was published before the bag is finished
(bringup's finish: the recorder drains); the count is checked (exit status 1 if short).

``origin_sim_s`` is the simulation time of the trajectory's t = 0: the stamp of the first
recorded ``commands`` message (the commander's first tick) plus ``start_delay_s``. Analyse
with ``vocaltract experiments dynamics --bag OUT --out DIR`` (core, no ROS).

Run::

    run_dynamics_experiment --out runs/sec2d_bags [--quick] [--trials NAME ...]
    vocaltract experiments dynamics --bag runs/sec2d_bags --out runs/experiments
"""

import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path

import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
import yaml

from vocaltract_ros.topics import ARTICULATOR_STATE

#: Format tag of trials.yaml.
TRIALS_FORMAT = 'vocaltract-sec2d-trials/1'


def _parse_args(argv):
    parser = argparse.ArgumentParser(prog='run_dynamics_experiment', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=Path, required=True, help='folder of the bag set')
    parser.add_argument('--quick', action='store_true', help='the reduced trial set')
    parser.add_argument('--trials', nargs='*', help='only these trial names')
    parser.add_argument('--basis-file', help='command basis (default: the simulator\'s)')
    parser.add_argument('--config', help='experiment parameters (default '
                                         'config/experiments.yaml)')
    parser.add_argument('--real-time-factor', type=float,
                        help='simulator real_time_factor (default: dynamics.ros of the '
                             'experiment parameters)')
    parser.add_argument('--domain-id', type=int,
                        help='ROS domain of the run (default: ROS_DOMAIN_ID if set, else a '
                             'random one in 1..101, so that other ROS processes on the '
                             'machine are not recorded)')
    parser.add_argument('--overwrite', action='store_true',
                        help='re-record trials whose bag exists (default: keep them)')
    return parser.parse_args(argv)


def trial_plan(cfg, names=None):
    """The trials to play (dicts of vocaltract.analysis.experiments.dynamics.trial_list)."""
    from vocaltract.analysis.experiments.dynamics import trial_list
    trials = trial_list(cfg)
    if names:
        unknown = set(names) - {t['name'] for t in trials}
        if unknown:
            raise SystemExit(f'unknown trial(s) {sorted(unknown)}; known: '
                             f'{", ".join(t["name"] for t in trials)}')
        trials = [t for t in trials if t['name'] in names]
    return trials


def origin_from_bag(bag, start_delay_s):
    """Simulation time [s] of the trajectory's t = 0 in a trial bag (module docstring)."""
    from vocaltract.io.bag import read_bag
    data = read_bag(bag, topics=['/commands'])
    if '/commands' not in data:
        raise RuntimeError(f'bag {bag} holds no commands message')
    return float(data['/commands'].t[0]) + float(start_delay_s)


def play_trial(trial, ros_cfg, duration_s, out, basis_file, model, stop):
    """Run one trial through Bringup; returns its bringup summary (dict)."""
    from vocaltract_ros.bringup import Bringup, options
    settle = float(ros_cfg['settle_s'])
    opts = options(trajectory=trial['trajectory'], output=str(out),
                   real_time_factor=float(ros_cfg['real_time_factor']),
                   basis_file=basis_file, duration_s=settle + duration_s
                   + float(ros_cfg['margin_s']), no_fitter=True)
    bringup = Bringup(opts, model=model, simulator_parameters=[
        Parameter('start_configuration', value='neutral'),
        Parameter('command_timing', value='stamp'),
        Parameter('command_wait_s', value=float(ros_cfg['command_wait_s']))],
        commander_parameters=[
        Parameter('rate_hz', value=float(ros_cfg['commander_rate_hz'])),
        Parameter('lead_s', value=float(ros_cfg['commander_lead_s']))])
    try:
        bringup.commander.set_parameters([
            Parameter('cocontraction_override', value=float(trial['cocontraction'])),
            Parameter('start_delay_s', value=settle)])
        bringup.start()
        why = bringup.run(stop)
        # finish() stops the simulation and lets the recorder write every state message
        # before it finishes the bag (under load it lags the simulator by seconds)
        summary = bringup.finish()
        summary['stopped_by'] = why
        sim = bringup.simulator
        period_ns = round(1e9 / sim.get_parameter('publish_rate_hz').value)
        expected = sim.simulation_time_ns // period_ns + 1
        topic = sim.resolve_topic_name(ARTICULATOR_STATE)
        summary['state_messages'] = {'expected': int(expected), 'recorded': int(
            summary['recorded'].get(topic, 0))}
        return summary
    finally:
        bringup.destroy()


def main(args=None):
    """Console script; returns 0 when every trial gave a complete bag (1 otherwise, with the
    reason on stderr when it could not run)."""
    from vocaltract.errors import VocalTractError
    from vocaltract_ros.spin import report_failure

    try:
        return _run(args)
    except VocalTractError as err:
        return report_failure(err)


def _run(args):
    from vocaltract.io.bag import bag_is_complete
    from vocaltract.analysis.experiments.common import load_config
    from vocaltract.physics.model import Model
    from vocaltract_ros.bringup import check_config_dir, choose_domain, params_file_args

    argv = sys.argv if args is None else list(args)
    opts = _parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    cfg = load_config(opts.config, quick=opts.quick)['dynamics']
    ros_cfg = dict(cfg['ros'])
    if opts.real_time_factor is not None:
        if opts.real_time_factor < 0:
            raise SystemExit('--real-time-factor must be >= 0')
        ros_cfg['real_time_factor'] = opts.real_time_factor
    trials = trial_plan(cfg, opts.trials)
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    print(f'ROS_DOMAIN_ID={choose_domain(opts.domain_id)}', file=sys.stderr, flush=True)
    rclpy.init(args=[argv[0], *params_file_args(check_config_dir(None)), '--', *argv[1:]],
               signal_handler_options=SignalHandlerOptions.NO)
    opts.out.mkdir(parents=True, exist_ok=True)
    index_path = opts.out / 'trials.yaml'
    index = {'format': TRIALS_FORMAT, 'created_by': 'run_dynamics_experiment',
             'quick': bool(opts.quick), 'ros': ros_cfg, 'trials': []}
    if index_path.exists():
        old = yaml.safe_load(index_path.read_text()) or {}
        index['trials'] = [t for t in old.get('trials', [])
                           if t['name'] not in {tr['name'] for tr in trials}]
    status = 0
    start = time.monotonic()
    try:
        from vocaltract.control.trajectory import load_trajectory
        model = Model.from_config()
        for i, trial in enumerate(trials):
            if stop.is_set():
                status = 1
                break
            bag = opts.out / trial['name']
            duration = float(cfg.get('duration_s') or load_trajectory(
                trial['trajectory']).duration_s)
            if bag.exists() and bag_is_complete(bag) and not opts.overwrite:
                summary = {'kept': True}
            else:
                if bag.exists():
                    import shutil
                    shutil.rmtree(bag)
                t0 = time.monotonic()
                summary = play_trial(trial, ros_cfg, duration, bag, opts.basis_file, model,
                                     stop)
                print(f'[{i + 1}/{len(trials)}] {trial["name"]}: '
                      f'{summary["simulation_time_s"]:.2f} s simulated in '
                      f'{time.monotonic() - t0:.1f} s, bag complete {summary["bag_complete"]}',
                      file=sys.stderr, flush=True)
                sm = summary['state_messages']
                if not summary['bag_complete'] or sm['recorded'] != sm['expected']:
                    status = 1
                    print(f'  {trial["name"]}: {sm["recorded"]} state messages recorded, '
                          f'{sm["expected"]} published', file=sys.stderr, flush=True)
            entry = {**trial, 'bag': trial['name'], 'start_delay_s': float(ros_cfg['settle_s']),
                     'played_s': duration,
                     'origin_sim_s': origin_from_bag(bag, ros_cfg['settle_s']),
                     'simulation': {k: summary.get(k) for k in (
                         'simulation_time_s', 'wall_time_s', 'real_time_factor_achieved',
                         'real_time_factor_target', 'input_source', 'command_basis',
                         'bag_complete', 'state_messages', 'kept')}}
            index['trials'] = [t for t in index['trials'] if t['name'] != trial['name']]
            index['trials'].append(entry)
            index_path.write_text(yaml.safe_dump(index, sort_keys=False))
    finally:
        rclpy.try_shutdown()
    print(json.dumps({'out': str(opts.out), 'trials': len(index['trials']),
                      'wall_time_s': time.monotonic() - start, 'status': status}), flush=True)
    return status


if __name__ == '__main__':
    sys.exit(main())
