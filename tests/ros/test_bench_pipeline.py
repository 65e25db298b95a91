"""bench_pipeline run as a user runs it, in a reduced form (0.5 s of paced simulation, 0.3 s
free runs): every variant completes, its report means what it says (a state per publish
period from t = 0, every one in a complete bag, the inputs counted); no speed is checked
(that is the benchmark's own output)."""

import os
from pathlib import Path

import yaml
from ros_helpers import run_json

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'simulator.yaml'
STATE_TOPICS = ('/clock', '/articulator_state', '/mesh_state', '/muscle_state')


def test_reduced_bench_pipeline_reports_every_variant(executable, tmp_path):
    result = run_json([executable('bench_pipeline'), '--duration-s', '0.5',
                       '--free-run-s', '0.3', '--json'], tmp_path)
    assert result['ros_domain_id'] == int(os.environ['ROS_DOMAIN_ID'])
    sim = yaml.safe_load(CONFIG.read_text())['simulator']['ros__parameters']
    rate = sim['publish_rate_hz']
    assert len(result['paced']) == 3
    for paced in result['paced']:
        what = paced['variant']
        assert paced['bag_complete'] and paced['messages_lost_total'] == 0, what
        assert paced['simulation_time_s'] >= 0.5, what
        # one state per publish period from t = 0 on, each recorded, on the stamp grid
        published = round(paced['simulation_time_s'] * rate) + 1
        for topic in STATE_TOPICS:
            counts = paced['messages'][topic]
            assert counts['published'] == counts['recorded'] == published, (what, topic)
            assert counts['grid_holes'] == 0, (what, topic)
        assert paced['inputs_published'] >= 1, what
        inputs = paced['messages']['/' + paced['input']]
        assert inputs['published'] == inputs['recorded'] == paced['inputs_published'], what
        assert paced['paced_chunks'] >= paced['deadline_misses'] >= 0, what
    free = result['free_run']
    assert [f['publish_rate_hz'] for f in free] == [rate, 1000.0, rate]
    assert [round(f['switch_interval_s'], 6) for f in free] == [
        sim['switch_interval_s'], sim['switch_interval_s'], 0.005]
    assert all(f['publishes'] > 0 and f['real_time_factor'] > 0 for f in free)
    assert set(result['targets_met']) == {'free_run_200_hz', *(p['variant']
                                                               for p in result['paced'])}
