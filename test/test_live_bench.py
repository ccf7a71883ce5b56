"""`vehicle-sim bench --live` report helpers (no ROS: the live run itself is a benchmark)."""
import numpy as np

from vehicle_sim.node import live_bench


def test_late_ticks_are_counted_from_the_node_samples(tmp_path):
    report = tmp_path / 'node_timing.json'
    np.savez_compressed(tmp_path / 'node_timing_ticks.npz', late=np.array([0.0, 1e-4, 3e-4, 2e-3]))
    assert live_bench._late_ticks(report) == {'ticks': 4, 'threshold_s': 0.0002, 'late': 2}
    assert live_bench._late_ticks(tmp_path / 'missing.json') is None


def test_report_shows_late_ticks_and_steal():
    node = {'wall_running': 10.0, 'period_p50': 0.002, 'period_p99': 0.0021, 'period_max': 0.004,
            'step_size': 0.002, 'period_error_p50': 0.0, 'period_error_p99': 1e-4,
            'period_error_max': 2e-3, 'step_time_mean': 8e-5, 'step_time_max': 1e-3,
            'overruns': 1, 'dropped_steps': 0, 'steps': 5000, 'drift': -1e-7}
    text = live_bench.format_report({'duration_s': 10.0, 'node': node, 'node_cpu_share': 0.3,
                                     'cpu_steal_s': 0.25, 'rates_hz': {'odom': 100.0}, 'bag': 'b',
                                     'late_ticks': {'ticks': 5000, 'threshold_s': 0.0002, 'late': 10}})
    assert 'ticks started > 0.2 ms late: 10 of 5000 (0.20 %)' in text
    assert 'CPU steal (whole VM, measured window) 0.25 s' in text
    assert 'drift sim - wall -0.0 ms' in text and 'dropped steps 0 of 5000' in text


def test_bad_param_is_refused_before_anything_starts(capsys):
    assert live_bench.main(['--param', 'sched_slice=0']) == 2
    assert 'expected NAME:=VALUE' in capsys.readouterr().err
