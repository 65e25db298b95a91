"""Fitter node: the static inversion of observed frames, on request and live (issues 4, 16).

Service ``fit_frame`` (vocaltract_msgs/srv/FitFrame): the request's contour, and the
observed incisor MN, jaw pose, hyoid pose and larynx height (each used only when its
``*_observed`` flag is set), are fitted by :class:`vocaltract.inversion.fit.Fitter` (static
equilibrium, upper nodes on the contour, observed bones met; cost ``cocontraction``, eq. 3,
or ``force``). The response carries ``success`` (the paper's criterion), ``status``
(optimal | feasible | approximate | failed | malformed), the lambdas (m, model fibre order,
names in ``fibre_names``), the fitted configuration as ``state`` (ArticulatorState, rates
zero, stamped with the request's header) and ``mesh`` (MeshState, velocities zero, palate
contact force magnitudes in N), the largest node distance from the contour and the contour
RMS (m, definitions in :mod:`vocaltract.inversion.fit`), the largest absolute generalised-force
residual (N; torque rows N m), the cost value, the solver iterations and the solve time (s).
When no configuration meets the observation, the answer is the nearest static equilibrium
with bounded forces (status ``approximate``, success false).

Live stream: the node subscribes to ``observed_frame`` (vocaltract_msgs/ObservedFrame, the
request's fields with a header) and publishes each fit on ``fitted_frame``
(vocaltract_msgs/FittedFrame, the response's fields with the frame's header and the count
of frames skipped before it). Frames are fitted in order of arrival, each warm-started from
the stream's previous fit, by a worker thread: a frame that arrives while a fit is running
waits in a one-frame mailbox, and a newer one replaces it (the replaced frame is skipped and
counted). So when the fitter falls behind it fits the newest frame. ``diagnostics``
(diagnostic_msgs/DiagnosticArray, about every ``diagnostics_period_s``) reports the frames
received, fitted, skipped and refused, the outcomes and the solve times.

Malformed requests or frames (NaN/inf, fewer than 5 contour points, x/y of different
lengths, unordered or self-intersecting contour, contour outside the oral cavity, unknown
cost, a wrong-length ``initial_lambda_m``) are answered with ``success = false``, status
``malformed`` and a message that says what is wrong, and logged as (throttled) warnings; the
node keeps serving in every case.

Concurrency: the service has its own MutuallyExclusive callback group; the core fitter is
shared by the service and the stream and guarded by a lock, so requests and frames are
fitted one after the other, each with a correct answer, under any executor.

Warm start of a request: ``initial_lambda_m`` (if given) seeds the forces from the static
equilibrium of those lambdas; otherwise, with ``warm_start`` true, the previous successful
fit of a request is the starting point, else the rest geometry.

Run::

    fitter --ros-args --params-file config/fitter.yaml
"""

import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point
import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header
from vocaltract.errors import DivergenceError, VocalTractError
from vocaltract.inversion.fit import COSTS, Fitter as CoreFitter
from vocaltract.inversion.observation import FitInputError, FitResult, Observation
from vocaltract.physics.model import BONE_DOFS, Model
from vocaltract_msgs.msg import ArticulatorState, FittedFrame, MeshState, ObservedFrame
from vocaltract_msgs.srv import FitFrame

from . import topics
from .spin import spin_node

SERVICE = 'fit_frame'
FRAME_ID = 'vocaltract'
#: Status of a refused request or frame.
MALFORMED = 'malformed'
#: Solve times kept for the diagnostics' median [fits].
TIME_WINDOW = 200


class FitterError(VocalTractError):
    """The node cannot start (bad parameters)."""


def observation_from_request(request) -> tuple[Observation, str]:
    """(Observation, cost) of a FitFrame request or an ObservedFrame; raises FitInputError
    when malformed."""
    cx, cy = np.asarray(request.contour_x, float), np.asarray(request.contour_y, float)
    if cx.shape != cy.shape:
        raise FitInputError(f'contour_x has {cx.size} values but contour_y {cy.size}')
    cost = request.cost or 'cocontraction'
    if cost not in COSTS:
        raise FitInputError(f'unknown cost {cost!r}; expected one of {COSTS} (or empty)')

    def finite(values, name):
        arr = np.asarray(values, float)
        if not np.all(np.isfinite(arr)):
            raise FitInputError(f'{name} contains NaN or inf')
        return arr
    obs = Observation(
        contour=finite(np.column_stack([cx, cy]), 'contour'),
        incisor=finite([request.mn.x, request.mn.y], 'mn') if request.mn_observed else None,
        larynx_height=float(finite(request.larynx_height, 'larynx_height'))
        if request.larynx_observed else None,
        jaw=tuple(finite([request.jaw_x0, request.jaw_rotation], 'jaw pose'))
        if request.jaw_observed else None,
        hyoid=tuple(finite([request.hyoid_x, request.hyoid_y, request.hyoid_angle],
                           'hyoid pose')) if request.hyoid_observed else None)
    return obs, cost


class Fitter(Node):
    """Serves FitFrame and fits the observed_frame stream (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('fitter', **kwargs)
        self.declare_parameter('warm_start', True)
        self.declare_parameter('rows', 6)
        self.declare_parameter('cols', 8)
        self.declare_parameter('diagnostics_period_s', 1.0, ParameterDescriptor(
            description='Period of the diagnostics [s, wall]', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.05, to_value=60.0)]))
        rows = self.get_parameter('rows').value
        cols = self.get_parameter('cols').value
        try:
            self._model = Model.from_config(rows, cols)
            self._fitter = CoreFitter(self._model)
        except VocalTractError as exc:
            self.get_logger().error(f'cannot build the model: {exc}')
            raise FitterError(str(exc)) from exc
        self._lock = threading.Lock()
        self._last: FitResult | None = None
        self._served = 0
        # the stream: a one-frame mailbox filled by the subscription, emptied by the worker
        self._mail = threading.Condition()
        self._pending = None
        self._skipped_pending = 0
        self._stream_last: FitResult | None = None
        self._stopping = False
        self._stats = dict(received=0, fitted=0, skipped=0, malformed=0, optimal=0,
                           feasible=0, approximate=0, failed=0)
        self._times: list[float] = []
        self._group = MutuallyExclusiveCallbackGroup()
        self._srv = self.create_service(FitFrame, SERVICE, self._on_fit,
                                        callback_group=self._group)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self._sub = self.create_subscription(
            ObservedFrame, topics.OBSERVED_FRAME, self._on_observed, qos,
            callback_group=MutuallyExclusiveCallbackGroup())
        self._pub = self.create_publisher(FittedFrame, topics.FITTED_FRAME, qos)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self._diagnostics_timer = self.create_timer(
            self.get_parameter('diagnostics_period_s').value, self._publish_diagnostics,
            callback_group=MutuallyExclusiveCallbackGroup(),
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._worker = threading.Thread(target=self._work, name='fitter_stream', daemon=True)
        self._worker.start()
        self.get_logger().info(
            f'serving {self.resolve_service_name(SERVICE)} and fitting '
            f'{self.resolve_topic_name(topics.OBSERVED_FRAME)} -> '
            f'{self.resolve_topic_name(topics.FITTED_FRAME)} ({rows} x {cols} mesh, '
            f'{self._model.ndof} DOF)')

    def destroy_node(self):
        with self._mail:
            self._stopping = True
            self._mail.notify_all()
        self._worker.join(timeout=30.0)
        super().destroy_node()

    def statistics(self) -> dict:
        """Counters of the stream (received, fitted, skipped, malformed and per status)."""
        with self._mail:
            return dict(self._stats)

    # -- the service ----------------------------------------------------------------------
    def _warm(self, request) -> FitResult | None:
        lam = np.asarray(request.initial_lambda_m, float)
        if lam.size:
            n = self._model.kernel.n_fibres
            if lam.size != n:
                raise FitInputError(f'initial_lambda_m has {lam.size} values; the model has '
                                    f'{n} fibres (or leave it empty)')
            if not np.all(np.isfinite(lam)):
                raise FitInputError('initial_lambda_m contains NaN or inf')
            try:
                q = self._model.equilibrium(lam).y[:self._model.ndof]
            except DivergenceError as exc:
                self.get_logger().warning(f'initial_lambda_m: no static equilibrium '
                                          f'({exc}); starting from rest')
                return None
            force = self._fitter.forces_from_lambda(q, lam)
            return FitResult(success=True, message='initial lambda', lam=lam, q=q,
                             contour_rms_m=np.nan, max_contour_dist_m=np.nan,
                             equilibrium_residual_n=np.nan, relative_residual=np.nan,
                             cost_name='', cost=np.nan, iterations=0, solve_time_s=0.0,
                             force=force, arc_fraction=self._fitter.rest_fraction.copy(),
                             status='optimal')
        if self.get_parameter('warm_start').value:
            return self._last
        return None

    def _on_fit(self, request, response):
        with self._lock:
            self._served += 1
            try:
                obs, cost = observation_from_request(request)
                warm = self._warm(request)
                result = self._fitter.fit(obs, warm=warm, cost=cost)
            except FitInputError as exc:
                self.get_logger().warning(f'fit_frame: malformed request: {exc}')
                return self._refuse(response, f'malformed request: {exc}')
            except Exception as exc:                      # noqa: BLE001 — keep serving
                self.get_logger().error(f'fit_frame: unexpected error: {exc!r}')
                return self._refuse(response, f'internal error: {exc!r}')
            if result.success:
                self._last = result
        if not result.success:
            self.get_logger().warning(f'fit_frame: {result.status}: {result.message}')
        self._fill(response, result, request.header)
        return response

    def _refuse(self, out, message):
        out.success = False
        out.status = MALFORMED
        out.message = message
        out.fibre_names = list(self._model.fibre_names)
        return out

    def _fill(self, out, result: FitResult, header) -> None:
        """The FitFrame response or FittedFrame fields of ``result``."""
        m = self._model
        out.success = bool(result.success)
        out.status = result.status
        out.message = result.message
        out.fibre_names = list(m.fibre_names)
        out.lambda_m = [float(v) for v in result.lam]
        q = result.q
        state = ArticulatorState(header=Header(stamp=header.stamp, frame_id=FRAME_ID))
        for i, name in enumerate(BONE_DOFS):
            setattr(state, name, float(q[m.kernel.ij + i]))
        lm = m.landmarks_q(q)
        for name in ('MN', 'TT', 'TB', 'TD'):
            setattr(state, name.lower(), Point(x=float(lm[name][0]), y=float(lm[name][1])))
        out.state = state
        x = m.node_positions_q(q)
        fc = m.contact_forces(m.state_from(q))
        n = x.shape[0]
        out.mesh = MeshState(
            header=Header(stamp=header.stamp, frame_id=FRAME_ID), rows=m.geometry.rows,
            cols=m.geometry.cols, x=x[:, 0].tolist(), y=x[:, 1].tolist(), vx=[0.0] * n,
            vy=[0.0] * n, contact_force=np.linalg.norm(fc, axis=1).tolist())
        out.node_distance_max = float(result.node_distance_max)
        out.contour_rms = float(result.contour_rms_m)
        out.equilibrium_residual = float(result.equilibrium_residual_n)
        out.cost_value = float(result.cost)
        out.iterations = int(result.iterations)
        out.solve_time = float(result.solve_time_s)

    # -- the stream -----------------------------------------------------------------------
    def _on_observed(self, msg):
        with self._mail:
            self._stats['received'] += 1
            if self._pending is not None:
                self._skipped_pending += 1
                self._stats['skipped'] += 1
            self._pending = msg
            self._mail.notify()

    def _work(self):
        """The stream's worker: fit the frame in the mailbox, publish, repeat."""
        while True:
            with self._mail:
                while self._pending is None and not self._stopping:
                    self._mail.wait()
                if self._stopping:
                    return
                msg, skipped = self._pending, self._skipped_pending
                self._pending, self._skipped_pending = None, 0
            out = FittedFrame(header=msg.header, skipped=skipped)
            try:
                obs, cost = observation_from_request(msg)
                with self._lock:
                    result = self._fitter.fit(obs, warm=self._stream_last, cost=cost)
            except FitInputError as exc:
                self._refuse(out, f'malformed frame: {exc}')
                self.get_logger().warning(f'observed_frame: malformed frame: {exc}',
                                          throttle_duration_sec=2.0)
                status = MALFORMED
            except Exception as exc:                      # noqa: BLE001 — keep fitting
                self._refuse(out, f'internal error: {exc!r}')
                out.status = 'failed'
                self.get_logger().error(f'observed_frame: unexpected error: {exc!r}',
                                        throttle_duration_sec=2.0)
                status = 'failed'
            else:
                self._fill(out, result, msg.header)
                status = result.status
                if result.success:
                    self._stream_last = result
            with self._mail:
                self._stats[status] += 1
                if status != MALFORMED:
                    self._stats['fitted'] += 1
                    self._times.append(out.solve_time)
                    del self._times[:-TIME_WINDOW]
            self._pub.publish(out)

    def _publish_diagnostics(self):
        with self._mail:
            stats, times = dict(self._stats), list(self._times)
        values = [KeyValue(key=k, value=str(v)) for k, v in stats.items()]
        values.append(KeyValue(key='requests_served', value=str(self._served)))
        if times:
            values.append(KeyValue(key='solve_time_median_s', value=f'{np.median(times):.4f}'))
            values.append(KeyValue(key='solve_time_max_s', value=f'{np.max(times):.4f}'))
        level = DiagnosticStatus.WARN if stats['skipped'] else DiagnosticStatus.OK
        message = (f'{stats["fitted"]} frames fitted, {stats["skipped"]} skipped, '
                   f'{stats["malformed"]} refused')
        self._pub_diagnostics.publish(DiagnosticArray(
            header=Header(stamp=self.get_clock().now().to_msg()),
            status=[DiagnosticStatus(level=level, name=f'{self.get_name()}: stream',
                                     message=message, hardware_id='vocaltract',
                                     values=values)]))


def main(args=None):
    """Run the fitter until SIGINT/SIGTERM; returns the exit status (1: cannot start)."""
    return spin_node(Fitter, args)


if __name__ == '__main__':
    sys.exit(main())
