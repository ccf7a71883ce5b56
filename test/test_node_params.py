"""The node's parameter table (vehicle_sim/node/params.py): the docs table, Settings, the
descriptors, and a run-time change through the table."""
import dataclasses
from pathlib import Path

import pytest

from vehicle_sim.node import params

ROOT = Path(__file__).resolve().parent.parent


def test_the_docs_table_is_the_one_the_spec_table_generates():
    text = (ROOT / 'docs' / 'NODE.md').read_text(encoding='utf-8')
    assert params.replace_docs_table(text) == text, \
        'docs/NODE.md is stale: python -m vehicle_sim.node.params --write docs/NODE.md'


def test_a_changed_spec_changes_the_docs_table(monkeypatch):
    before = params.docs_table()
    spec = params.BY_NAME['command_timeout']
    monkeypatch.setattr(params, 'SPECS', tuple(dataclasses.replace(s, default=0.7) if s is spec else s
                                               for s in params.SPECS))
    assert params.docs_table() != before and '| `command_timeout` | double | 0.7 |' in params.docs_table()


def test_settings_are_frozen_typed_and_default_to_the_table():
    s = params.settings_from({})
    assert [f.name for f in dataclasses.fields(s)] == [spec.name for spec in params.SPECS]
    assert s.step_size == 0.002 and s.joy_throttle_range == (1.0, -1.0) and s.publish_clock is True
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.step_size = 0.001
    t = params.updated(s, {'odom_rate': 50, 'joy_brake_range': [1, 0]})
    assert t.odom_rate == 50.0 and isinstance(t.odom_rate, float) and t.joy_brake_range == (1.0, 0.0)
    assert s.odom_rate == 100.0                                   # the old object is unchanged
    with pytest.raises(ValueError, match='run_mode'):
        params.settings_from({'run_mode': 'warp'})


def test_descriptors_follow_the_table():
    from rcl_interfaces.msg import ParameterType
    d = {spec.name: params.descriptor(spec) for spec in params.SPECS}
    assert d['step_size'].read_only and not d['odom_rate'].read_only
    assert d['step_size'].type == ParameterType.PARAMETER_DOUBLE
    assert (d['step_size'].floating_point_range[0].from_value,
            d['step_size'].floating_point_range[0].to_value) == (0.0005, 0.02)
    assert d['joy_brake_axis'].integer_range[0].to_value == 64 and not d['joy_brake_axis'].floating_point_range
    assert d['joy_steering_range'].type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert d['time_origin'].additional_constraints == 'one of zero, wall'
    assert params.DYNAMIC == {s.name for s in params.SPECS if not d[s.name].read_only}


def test_the_shipped_parameter_file_lists_the_table():
    import yaml
    listed = yaml.safe_load((ROOT / 'config' / 'node_params.yaml').read_text())['/**']['ros__parameters']
    table = {s.name: (list(s.default) if isinstance(s.default, tuple) else s.default)
             for s in params.SPECS if s.name != 'model_factory'}
    assert listed == table


@pytest.mark.ros
def test_a_run_time_change_swaps_the_settings_and_the_plant_schedule():
    rclpy = pytest.importorskip('rclpy')
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from fake_model import node_factory
    from vehicle_sim.node import VehicleSimNode
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = VehicleSimNode(context=ctx, model_factory=node_factory, autostart=False,
                              parameter_overrides=[Parameter('initial_speed', value=3)])
        assert node.settings.initial_speed == 3.0            # an integer for a double
        before = node.settings
        results = node.set_parameters([Parameter('publish_tf', value=False),
                                       Parameter('imu_rate', value=50.0),
                                       Parameter('timeout_brake', value=0.25)])
        assert all(r.successful for r in results)
        assert node.settings is not before and not node.settings.publish_tf
        assert node.plant.period('tf') == 0 and node.plant.period('imu') == 10
        assert node.inputs.safe_brake == 0.25
        bad = node.set_parameters([Parameter('clock_rate', value=30.0)])[0]
        assert not bad.successful and 'divide' in bad.reason and node.plant.period('clock') == 1
        assert not node.set_parameters([Parameter('vehicle', value='other')])[0].successful
        node.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
