"""The common ``main`` of the nodes: init, spin until SIGINT/SIGTERM, clean shutdown.

An executable that cannot start or run prints one line on stderr, ``<name>: error: <cause>``
(:func:`report_failure`), and exits 1: a missing or malformed data or parameter file, a
parameter the node refuses, an unwritable bag folder. The line names the file or parameter
and, where there is one, what to do about it. :func:`init` first points Fast DDS at the
package's profile (:func:`use_dds_profile`).
"""

import gc
import os
import sys
import threading
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.task import Future
from vocaltract.errors import VocalTractError


#: The Fast DDS profile of the nodes (in share/vocaltract_ros/config) and the variables that
#: name a profile file (Fast DDS 2.x reads the first, 3.x the second).
DDS_PROFILE_FILE = 'fastdds_profiles.xml'
DDS_PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: Longest wait of one EventsExecutor turn in :func:`spin_node` [s].
EVENTS_SPIN_TIMEOUT_S = 0.2
#: How long an EventsExecutor error waits for a signal's shutdown to follow [s].
SHUTDOWN_WAIT_S = 1.0


def report_failure(err, program=None) -> int:
    """Print ``<program>: error: <err>`` on stderr; returns the exit status 1."""
    program = program or Path(sys.argv[0]).name
    print(f'{program}: error: {err}', file=sys.stderr, flush=True)
    return 1


def use_dds_profile() -> None:
    """Point Fast DDS at the package's profile (``config/fastdds_profiles.xml``, installed in
    ``share/vocaltract_ros/config``: a deeper shared-memory port, so that a process short of
    CPU under a flood drops no samples, and reliable writers that send heartbeats every 50 ms
    instead of 3 s, so that a sample lost on the way is resent within about that) unless
    ``FASTRTPS_DEFAULT_PROFILES_FILE`` or ``FASTDDS_DEFAULT_PROFILES_FILE`` is set already or
    the package's share folder is not found. Must run before the process's first rclpy
    context (Fast DDS reads the file once); child processes inherit it."""
    if any(name in os.environ for name in DDS_PROFILE_VARIABLES):
        return
    try:
        from vocaltract_ros.share import config_dir
        profile = config_dir() / DDS_PROFILE_FILE
    except VocalTractError:
        return
    if profile.is_file():
        os.environ[DDS_PROFILE_VARIABLES[0]] = str(profile)


def init(args=None, **kwargs) -> None:
    """``rclpy.init`` (after :func:`use_dds_profile`), with a malformed ``--ros-args`` or
    parameter file reported as a :class:`VocalTractError` naming it (rclpy's own error is a
    bare RCLError)."""
    use_dds_profile()
    try:
        rclpy.init(args=args, **kwargs)
    except (RuntimeError, ValueError) as err:   # _rclpy.RCLError is a RuntimeError
        raise VocalTractError(f'cannot parse the ROS arguments or a --params-file '
                              f'({" ".join(str(err).split())})') from err


class SpinThread:
    """An executor spinning in a background thread, stopped in the order rclpy needs.

    ``Executor.shutdown()`` destroys the executor's guard conditions, and ``destroy_node()`` a
    node's entities; if the spinning thread is building its wait set at that moment, it fails
    (``AttributeError`` on a destroyed guard condition, ``InvalidHandle: cannot use
    Destroyable because destruction was requested``). So :meth:`stop` first ends the spin
    (a future the executor spins on is completed, which wakes it) and joins the thread, lets
    a MultiThreadedExecutor's worker pool finish the handlers it holds, then shuts the
    executor down; nodes are to be destroyed after that.

    Parameters
    ----------
    executor : rclpy.executors.Executor
    name : str
        Name of the thread.
    """

    def __init__(self, executor, name='executor'):
        self.executor = executor
        self._done = Future()
        self._thread = threading.Thread(target=self._spin, name=name, daemon=True)

    def _spin(self):
        try:
            self.executor.spin_until_future_complete(self._done)
        except ExternalShutdownException:
            pass    # the context was shut down (SIGINT in a node's main): nothing to spin

    def start(self):
        self._thread.start()

    def is_alive(self):
        return self._thread.is_alive()

    def stop(self, timeout_s=10.0):
        """End the spin, join the thread, then shut the executor down (waiting at most
        ``timeout_s`` for each)."""
        if not self._done.done():
            self._done.set_result(None)
        if self._thread.is_alive():
            self._thread.join(timeout=timeout_s)
        # A MultiThreadedExecutor may still hold handlers in its worker pool that were made
        # before the shutdown (they keep is_shutdown = False): run them to their end first,
        # or they trigger the guard condition shutdown() destroys ("The following exception
        # was never retrieved: cannot use Destroyable ...").
        pool = getattr(self.executor, '_executor', None)
        if pool is not None:
            pool.shutdown(wait=True)
        self.executor.shutdown(timeout_sec=timeout_s)


def freeze_heap() -> None:
    """Collect, then move every object made so far out of reach of the cyclic garbage
    collector (``gc.freeze``): the model, numba's and casadi's objects, the messages' types.

    A full (generation 2) collection walks every tracked object while it holds the
    interpreter lock; in the composed bringup (about 160,000 objects after start) one took
    70-300 ms and made the simulation's chunks that much late, in a separate simulator
    process less. After the freeze it walks only what was made since. Call it once a
    process has built its nodes, before their work starts."""
    gc.collect()
    gc.freeze()


class NodeExecutors:
    """An executor per node, each spinning in its own thread (SpinThread).

    Composed nodes that share one executor wait for each other: at each wake-up an rclpy
    executor rebuilds, in Python and under the interpreter lock, its wait set over every
    entity of every node it holds (each node has its parameter services besides its own),
    and a MultiThreadedExecutor hands each callback to a worker pool. Measured in the paced
    bringup with the fitter composed (``bench_pipeline``): a Commands message took 2.5 ms
    at the median and 7.6 ms at the 99th percentile from the probe to the simulator's
    callback with one 4-thread MultiThreadedExecutor, 1.0 / 1.6 ms with an executor per
    node. A slow callback (a fit, a reset that waits for the simulation) then holds up
    only its own node.

    Parameters
    ----------
    context : rclpy.context.Context, optional
    name : str
        Prefix of the threads' names.
    """

    def __init__(self, context=None, name='executor'):
        self._context, self._name = context, name
        self._spins = []
        self._started = False

    def add_node(self, node, threads=1):
        """Give ``node`` an executor of its own (spinning at once if already started): a
        SingleThreadedExecutor, or with ``threads`` > 1 a MultiThreadedExecutor for a node
        whose callback groups run concurrently."""
        executor = SingleThreadedExecutor(context=self._context) if threads == 1 else \
            MultiThreadedExecutor(num_threads=threads, context=self._context)
        executor.add_node(node)
        spin = SpinThread(executor, name=f'{self._name}:{node.get_name()}')
        self._spins.append(spin)
        if self._started:
            spin.start()

    def start(self):
        self._started = True
        for spin in self._spins:
            spin.start()

    def is_alive(self):
        """Every executor is still spinning."""
        return all(spin.is_alive() for spin in self._spins)

    def stop(self, timeout_s=10.0):
        """End every spin and shut the executors down (SpinThread.stop); nodes are to be
        destroyed after that."""
        for spin in self._spins:
            spin.stop(timeout_s)
        self._spins = []


def _shuts_down(wait_s: float) -> bool:
    """Whether the default context is shut down within ``wait_s`` seconds."""
    deadline = time.monotonic() + wait_s
    while rclpy.ok() and time.monotonic() < deadline:
        time.sleep(0.01)
    return not rclpy.ok()


def spin_node(factory, args=None, events=False) -> int:
    """Build the node with ``factory()`` and spin it; returns the process exit status.

    A :class:`VocalTractError` at start (a refused parameter, a missing or malformed data
    file, ...) or while spinning is reported with :func:`report_failure`: status 1, else 0.
    With ``events`` the node spins in rclpy's EventsExecutor (``spin_once`` in a loop: in
    rclpy 7.1.6 its ``spin()`` busy-loops and never runs timers), which dispatches each
    message without rebuilding a wait set: cheaper for a node that takes hundreds of
    messages a second (the acoustics node in bringup's paced run on the loaded 2-core
    machine: 210 and 241 of 2000 simulation chunks late, against 414 and 328 with rclpy.spin).
    An error that the EventsExecutor raises while the context shuts down ends the spin
    cleanly.
    """
    node = None
    status = 0
    try:
        init(args=args)
        node = factory()
        freeze_heap()
        if events:
            executor = EventsExecutor()
            executor.add_node(node)
            while rclpy.ok():
                try:
                    executor.spin_once(timeout_sec=EVENTS_SPIN_TIMEOUT_S)
                except RuntimeError:
                    # rclpy 7.1.6's EventsExecutor can raise (pybind11: "Unable to convert
                    # call argument '0' to Python object") from the event it was dispatching
                    # when SIGINT/SIGTERM arrived, before the signal handler has shut the
                    # context down: 2 of 6 runs of test_acoustics' executable test on a
                    # loaded machine. A stop if the shutdown follows, else a real error.
                    if not _shuts_down(SHUTDOWN_WAIT_S):
                        raise
                    break
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except VocalTractError as err:
        status = report_failure(err)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
