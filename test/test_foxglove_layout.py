"""config/foxglove/vehicle_sim.json, the shipped Foxglove layout: every plotted path names a
topic the node publishes and a field its message type has, and each indexed value is the
quantity its label says (tire_states / applied_inputs layouts of msg_adapters.outputs)."""
import json
import re
from pathlib import Path

import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable')

from msg_adapters import outputs as mo  # noqa: E402
from vehicle_sim.recording.topics import OUTPUT_TOPICS  # noqa: E402

LAYOUT_FILE = Path(__file__).resolve().parent.parent / 'config' / 'foxglove' / 'vehicle_sim.json'
NAMESPACE = '/vehicle'               # the node's default namespace (docs/NODE.md)
PATH = re.compile(r'^(?P<topic>/[\w/]+)\.(?P<fields>[\w.]+?)(\[(?P<index>\d+)\])?$')


@pytest.fixture(scope='module')
def layout():
    return json.loads(LAYOUT_FILE.read_text())


def _panels_in(tree):
    if isinstance(tree, str):
        return [tree]
    return _panels_in(tree['first']) + _panels_in(tree['second'])


def _plot_paths(layout):
    return [p for key, cfg in layout['configById'].items() if key.startswith('Plot!') for p in cfg['paths']]


def test_the_layout_shows_every_configured_panel_once(layout):
    shown = _panels_in(layout['layout'])
    assert sorted(shown) == sorted(layout['configById']) and len(set(shown)) == len(shown)


def test_every_plotted_path_is_a_field_of_a_published_topic(layout):
    topics = {f'{NAMESPACE}/{t.name}': t for t in OUTPUT_TOPICS if not t.name.startswith('/')}
    for entry in _plot_paths(layout):
        m = PATH.match(entry['value'])
        assert m, entry['value']
        assert m['topic'] in topics, f'{m["topic"]} is not a node output'
        value = mo.message_class(topics[m['topic']].type_name)()
        for field in m['fields'].split('.'):
            assert hasattr(value, field), entry['value']
            value = getattr(value, field)
        if m['index'] is None:
            assert isinstance(value, float), entry['value']
        else:
            names = {'tire_states': mo.TIRE_STATE_NAMES,
                     'applied_inputs': tuple(mo.APPLIED_INPUTS_LABEL.replace('_rad', '').split(','))}
            key = m['topic'].rsplit('/', 1)[1]
            assert names[key][int(m['index'])] == entry['label'], entry['value']


def test_the_3d_panel_follows_base_link_over_the_odom_grid_with_the_robot_description(layout):
    panel = layout['configById']['3D!vehicle']
    assert panel['followTf'] == mo.BASE_FRAME
    layers = {layer['layerId']: layer for layer in panel['layers'].values()}
    assert layers['foxglove.Grid']['frameId'] == mo.ODOM_FRAME
    urdf = layers['foxglove.Urdf']
    assert (urdf['sourceType'], urdf['topic']) == ('topic', f'{NAMESPACE}/robot_description')
