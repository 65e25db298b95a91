"""The fitter node: FitFrame answers, malformed requests, concurrent clients, the live
stream (observed_frame -> fitted_frame) and the bridge that drives the simulator with it."""

import signal
import threading
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.parameter import Parameter
import pytest
from vocaltract.inversion import corpus as corpus_module
from vocaltract.physics import maeda
from vocaltract.inversion.observation import Observation
from vocaltract.physics.model import Model
from vocaltract_msgs.msg import FittedFrame, Lambda, MeshState, MuscleState, ObservedFrame
from vocaltract_msgs.srv import FitFrame
from vocaltract_ros.fit_bridge import FitToLambda
from vocaltract_ros.fitter import Fitter
from vocaltract_ros.simulator import Simulator

from ros_helpers import Collector, wait_for, wait_for_subscribers

FIT_TIMEOUT = 240.0


@pytest.fixture(scope='module')
def model():
    return Model.from_config()


def _request(model, contour=None, cost=''):
    """A request for the rest geometry's own contour, incisor and larynx (a frame the
    model certainly reaches: its rest surface lies on Maeda's mean contour)."""
    c = maeda.mean_contour() if contour is None else contour
    q = model.rest_configuration()
    req = FitFrame.Request()
    req.header.stamp.sec = 7
    req.contour_x = [float(v) for v in c[:, 0]]
    req.contour_y = [float(v) for v in c[:, 1]]
    mn = model.landmarks_q(q)['MN']
    req.mn_observed = True
    req.mn.x, req.mn.y = float(mn[0]), float(mn[1])
    req.larynx_observed = True
    req.larynx_height = float(q[model.kernel.il])
    req.cost = cost
    return req


def _call_async(node, request, name='fit_frame', timeout=15):
    client = node.create_client(FitFrame, name)
    assert client.wait_for_service(timeout_sec=timeout), f'no service {name}'
    return client.call_async(request)


def _call(node, request):
    future = _call_async(node, request)
    wait_for(future.done, timeout=FIT_TIMEOUT, what='the FitFrame answer')
    return future.result()


def test_good_request_then_malformed_then_good(make_node, namespace, model):
    make_node(Fitter, namespace=namespace)
    client = make_node(namespace=namespace)
    good = _request(model)
    res = _call(client, good)
    assert res.success and res.status in ('optimal', 'feasible'), res.message
    assert 0.0 <= res.node_distance_max <= 5e-4
    assert list(res.fibre_names) == model.fibre_names
    lam = np.array(res.lambda_m)
    q = np.array(model.rest_configuration())
    # state and mesh are filled and agree with each other and with the request
    x = np.column_stack([res.mesh.x, res.mesh.y])
    assert x.shape == (model.geometry.rows * model.geometry.cols, 2)
    assert res.state.header.stamp.sec == 7
    assert res.state.larynx_height == pytest.approx(good.larynx_height, abs=1e-12)
    assert res.state.mn.x == pytest.approx(good.mn.x, abs=1e-9)
    tt = x[model.geometry.landmark_nodes['TT']]
    assert (res.state.tt.x, res.state.tt.y) == pytest.approx(tuple(tt), abs=1e-12)
    # equilibrium recomputed from the answer: rebuild Q from the mesh and bones
    k = model.kernel
    free = k.node_body == 0
    q[:k.ij] = x[free].ravel()
    q[k.ij:] = [res.state.jaw_x0, res.state.jaw_rotation, res.state.hyoid_x,
                res.state.hyoid_y, res.state.hyoid_angle, res.state.larynx_height]
    resid = np.max(np.abs(model.static_forces(q, lam)))
    assert resid <= 1e-6 * k.m_larynx * k.gravity
    assert res.equilibrium_residual == pytest.approx(resid, rel=1e-6, abs=1e-12)

    bad = {
        'NaN': _request(model, contour=np.where(np.eye(25, 2, -3) > 0, np.nan,
                                                maeda.mean_contour())),
        'at least 5': _request(model, contour=maeda.mean_contour()[:4]),
        'not ordered': _request(model, contour=maeda.mean_contour()[::-1]),
        'self-intersecting': _request(model, contour=maeda.mean_contour()[
            [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 14, 11, 12, 13, 10] + list(range(15, 25))]),
        'oral cavity': _request(model, contour=maeda.mean_contour() + [0.0, 0.05]),
        'unknown cost': _request(model, cost='energy'),
    }
    uneven = _request(model)
    uneven.contour_y = uneven.contour_y[:-1]
    bad['contour_y'] = uneven
    for needle, req in bad.items():
        res = _call(client, req)
        assert not res.success and res.status == 'malformed'
        assert needle in res.message, (needle, res.message)
    res = _call(client, good)          # still serving, and warm from the first fit
    assert res.success, res.message
    np.testing.assert_allclose(res.lambda_m, lam, atol=1e-6)


def test_concurrent_clients(make_node, namespace, model):
    make_node(Fitter, namespace=namespace)
    clients = [make_node(namespace=namespace) for _ in range(3)]
    requests = [_request(model), _request(model, cost='energy'), _request(model)]
    requests[2].header.stamp.sec = 9
    futures = [None] * 3

    def send(i):
        futures[i] = _call_async(clients[i], requests[i])
    threads = [threading.Thread(target=send, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wait_for(lambda: all(f is not None and f.done() for f in futures), timeout=FIT_TIMEOUT,
             what='three answers')
    a, b, c = (f.result() for f in futures)
    assert a.success and c.success, (a.message, c.message)
    assert not b.success and 'unknown cost' in b.message
    assert a.state.header.stamp.sec == 7 and c.state.header.stamp.sec == 9
    np.testing.assert_allclose(a.lambda_m, c.lambda_m, atol=1e-6)


STREAM_FRAMES = 100           # 2 s at 50 Hz
STREAM_START = 113


def _observed(frame, index):
    """The ObservedFrame of a corpus frame (contour, MN, larynx), stamped with ``index`` s."""
    o = Observation.from_corpus_frame(frame)
    msg = ObservedFrame()
    msg.header.stamp.sec = int(index)
    msg.contour_x = [float(v) for v in o.contour[:, 0]]
    msg.contour_y = [float(v) for v in o.contour[:, 1]]
    msg.mn_observed = True
    msg.mn.x, msg.mn.y = float(o.incisor[0]), float(o.incisor[1])
    msg.larynx_observed = True
    msg.larynx_height = float(o.larynx_height)
    return msg


def _play(publisher, messages, period=0.02):
    """Publish ``messages`` on an absolute 50 Hz schedule (a thread; returns it)."""
    def run():
        t0 = time.monotonic()
        for i, msg in enumerate(messages):
            delay = t0 + i * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            publisher.publish(msg)
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_live_stream_is_fitted_in_order(make_node, namespace, model, record_property):
    """2 s of corpus frames played at 50 Hz into observed_frame: every frame is either
    fitted (in order, each answer stamped as its frame) or counted as skipped, the newest
    frame is always fitted, and the counts agree with the node's diagnostics."""
    fitter = make_node(Fitter, namespace=namespace,
                       parameter_overrides=[Parameter('diagnostics_period_s', value=0.2)])
    probe = make_node(namespace=namespace)
    fitted = Collector(probe, FittedFrame, 'fitted_frame', qos=1000)
    diagnostics = Collector(probe, DiagnosticArray, 'diagnostics', qos=100)
    publisher = probe.create_publisher(ObservedFrame, 'observed_frame', 100)
    wait_for_subscribers([publisher])
    c = corpus_module.default_corpus()
    frames = [_observed(c.frame(STREAM_START + i), i) for i in range(STREAM_FRAMES)]
    _play(publisher, frames).join()

    def accounted():
        return len(fitted.messages) + sum(m.skipped for m in fitted.messages)
    wait_for(lambda: accounted() >= STREAM_FRAMES, timeout=FIT_TIMEOUT,
             what='every frame fitted or skipped')
    msgs = list(fitted.messages)
    stamps = [m.header.stamp.sec for m in msgs]
    skipped = sum(m.skipped for m in msgs)
    record_property('frames_skipped', skipped)
    print(f'\nlive stream: {len(msgs)} of {STREAM_FRAMES} frames fitted, {skipped} skipped; '
          f'solve time median {1e3 * np.median([m.solve_time for m in msgs]):.1f} ms, '
          f'iterations median {np.median([m.iterations for m in msgs]):.0f}')
    assert accounted() == STREAM_FRAMES
    assert stamps == sorted(set(stamps))                 # in order, each once
    assert stamps[-1] == STREAM_FRAMES - 1               # the newest is fitted
    # the skipped counts are the gaps between the fitted frames' stamps
    gaps = np.diff([-1] + stamps) - 1
    assert [m.skipped for m in msgs] == gaps.tolist()
    assert all(m.status in ('optimal', 'feasible', 'approximate') for m in msgs)
    assert sum(m.success for m in msgs) >= 0.8 * len(msgs)
    stats = fitter.statistics()
    assert (stats['received'], stats['fitted'], stats['skipped']) == \
        (STREAM_FRAMES, len(msgs), skipped)
    # a fitted frame is an equilibrium of its lambdas (recomputed from the message)
    ok = next(m for m in msgs if m.success)
    q = _configuration(model, ok)
    k = model.kernel
    assert np.max(np.abs(model.static_forces(q, np.array(ok.lambda_m)))) <= \
        1e-6 * k.m_larynx * k.gravity
    wait_for(lambda: any(kv.key == 'fitted' and kv.value == str(len(msgs))
                         for d in diagnostics.messages for st in d.status
                         for kv in st.values), timeout=30, what='the diagnostics')


def _configuration(model, msg):
    """Q rebuilt from a FittedFrame's mesh and bones."""
    k = model.kernel
    q = np.array(model.rest_configuration())
    x = np.column_stack([msg.mesh.x, msg.mesh.y])
    q[:k.ij] = x[k.node_body == 0].ravel()
    s = msg.state
    q[k.ij:] = [s.jaw_x0, s.jaw_rotation, s.hyoid_x, s.hyoid_y, s.hyoid_angle,
                s.larynx_height]
    return q


def test_malformed_frame_is_refused_and_the_stream_goes_on(make_node, namespace):
    make_node(Fitter, namespace=namespace)
    probe = make_node(namespace=namespace)
    fitted = Collector(probe, FittedFrame, 'fitted_frame', qos=100)
    publisher = probe.create_publisher(ObservedFrame, 'observed_frame', 100)
    wait_for_subscribers([publisher])
    c = corpus_module.default_corpus()
    bad = _observed(c.frame(STREAM_START), 0)
    bad.contour_y = bad.contour_y[:-1]
    publisher.publish(bad)
    wait_for(lambda: len(fitted.messages) >= 1, timeout=FIT_TIMEOUT, what='the refusal')
    first = fitted.messages[0]
    assert not first.success and first.status == 'malformed'
    assert 'contour_y' in first.message and first.header.stamp.sec == 0
    publisher.publish(_observed(c.frame(STREAM_START), 1))
    wait_for(lambda: len(fitted.messages) >= 2, timeout=FIT_TIMEOUT, what='the next fit')
    assert fitted.messages[1].success and fitted.messages[1].header.stamp.sec == 1


def test_fitted_lambdas_drive_the_simulator(make_node, namespace, model):
    """observed_frame -> fitter -> fitted_frame -> fit_to_lambda -> lambda -> simulator: the
    simulator applies each forwarded lambda (muscle_state echoes it) and, holding the last
    one, settles on the last fitted configuration (within 0.5 mm at every node)."""
    make_node(Fitter, namespace=namespace)
    bridge = make_node(FitToLambda, namespace=namespace)
    make_node(Simulator, namespace=namespace, parameter_overrides=[
        Parameter('real_time_factor', value=1.0), Parameter('lambda_timeout_s', value=0.0)])
    probe = make_node(namespace=namespace)
    fitted = Collector(probe, FittedFrame, 'fitted_frame', qos=1000)
    muscles = Collector(probe, MuscleState, 'muscle_state', qos=5000)
    mesh = Collector(probe, MeshState, 'mesh_state', qos=5000)
    publisher = probe.create_publisher(ObservedFrame, 'observed_frame', 100)
    wait_for_subscribers([publisher])
    wait_for(lambda: muscles.messages, timeout=60, what='the simulator running')
    c = corpus_module.default_corpus()
    n = 10
    _play(publisher, [_observed(c.frame(STREAM_START + i), i) for i in range(n)]).join()
    wait_for(lambda: fitted.messages and fitted.messages[-1].header.stamp.sec == n - 1,
             timeout=FIT_TIMEOUT, what='the last frame fitted')
    last = fitted.messages[-1]
    assert last.success, last.message
    lo, hi = model.lambda_range()
    target = np.clip(np.array(last.lambda_m), lo, hi)
    forwarded = sum(m.status in ('optimal', 'feasible', 'approximate')
                    for m in fitted.messages)
    wait_for(lambda: bridge.statistics()['forwarded'] == forwarded, timeout=30,
             what='every fit forwarded')

    def applied_since(i0):
        return next((i0 + j for j, m in enumerate(muscles.messages[i0:])
                     if np.allclose(m.lambda_m, target, rtol=0, atol=1e-12)), None)
    wait_for(lambda: applied_since(0) is not None, timeout=60, what='the last lambda applied')
    i0 = applied_since(0)
    t_applied = _seconds(muscles.messages[i0].header.stamp)
    # the simulator follows: it applied several of the fitted lambdas, not just the last
    seen = {tuple(np.round(m.lambda_m, 12)) for m in muscles.messages}
    fits = [tuple(np.round(np.clip(m.lambda_m, lo, hi), 12)) for m in fitted.messages
            if m.status != 'malformed']
    assert sum(f in seen for f in fits) >= 2
    # held, the last lambda brings the model to the last fitted configuration
    wait_for(lambda: mesh.messages and _seconds(mesh.messages[-1].header.stamp) >
             t_applied + 2.0, timeout=120, what='2 s of simulation holding the last lambda')
    x_sim = np.column_stack([mesh.messages[-1].x, mesh.messages[-1].y])
    x_fit = np.column_stack([last.mesh.x, last.mesh.y])
    err = np.max(np.linalg.norm(x_sim - x_fit, axis=1))
    assert err < 5e-4, f'largest node distance {1e3 * err:.3f} mm'


def _seconds(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


def test_fit_to_lambda_executable_forwards_and_exits_cleanly(executable, make_node, namespace,
                                                             processes, model):
    """The installed ``fit_to_lambda`` forwards a usable fit as a Lambda message (its lambdas,
    in the model's fibre order) and exits 0 on SIGINT."""
    probe = make_node(namespace=namespace)
    forwarded = Collector(probe, Lambda, 'lambda')
    publisher = probe.create_publisher(FittedFrame, 'fitted_frame', 10)
    process = processes([executable('fit_to_lambda'), '--ros-args',
                         '-r', f'__ns:={namespace}'])
    wait_for_subscribers([publisher], timeout=60)
    wait_for(lambda: probe.count_publishers(f'{namespace}/lambda') >= 1, timeout=60,
             what='the bridge\'s lambda publisher')
    lam = model.rest_lengths()
    publisher.publish(FittedFrame(success=True, status='optimal',
                                  fibre_names=list(model.fibre_names),
                                  lambda_m=[float(v) for v in lam]))
    message = forwarded.wait(1, timeout=30)[0]
    assert list(message.fibre_names) == list(model.fibre_names)
    np.testing.assert_allclose(message.lambda_m, lam)
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=30) == 0


def test_fitter_executable_answers_and_exits_cleanly(executable, make_node, processes, model):
    """The installed ``fitter`` as a user starts it (config/fitter.yaml, its own name):
    it fits the rest geometry's own frame onto its contour in static equilibrium, and exits
    0 on SIGINT."""
    config = Path(__file__).resolve().parents[2] / 'config' / 'fitter.yaml'
    process = processes([executable('fitter'), '--ros-args', '--params-file', str(config)])
    client = make_node()
    future = _call_async(client, _request(model), name='/fit_frame', timeout=120)
    wait_for(future.done, timeout=FIT_TIMEOUT, what='the FitFrame answer')
    res = future.result()
    assert res.success and res.status in ('optimal', 'feasible'), res.message
    assert 0.0 <= res.node_distance_max <= 5e-4
    assert list(res.fibre_names) == model.fibre_names
    assert res.equilibrium_residual <= 1e-6 * model.kernel.m_larynx * model.kernel.gravity
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
