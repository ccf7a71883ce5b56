"""The URDF generated from a vehicle file (vehicle_sim.robot_description, `vehicle-sim urdf`)
parses with ROS's own URDF parser (urdf_parser_py, PyPI urdfdom-py) and its movable joints are
exactly the wheel_states joints, so robot_state_publisher can pose it from /vehicle/wheel_states.
"""
import subprocess
import sys

import pytest

from msg_adapters.names import STEER_JOINTS, SUSPENSION_JOINTS, WHEEL_JOINTS, WHEEL_STATE_NAMES
from vehicle_sim.model.config import list_vehicles, load_vehicle_config
from vehicle_sim.robot_description import fixed_frames, urdf

urdf_parser = pytest.importorskip('urdf_parser_py.urdf', reason='urdfdom-py (the [test] extra) is not installed')

VEHICLES = list_vehicles()


def _parse(text):
    return urdf_parser.URDF.from_xml_string(text.encode())


@pytest.mark.parametrize('vehicle', VEHICLES)
def test_urdf_parses_and_its_movable_joints_are_the_wheel_states_joints(vehicle):
    robot = _parse(urdf(vehicle))
    movable = {j.name: j for j in robot.joints if j.type != 'fixed'}
    assert sorted(movable) == sorted(WHEEL_STATE_NAMES)
    for name in SUSPENSION_JOINTS:      # travel along base_link z, + bump
        assert (movable[name].type, list(movable[name].axis)) == ('prismatic', [0, 0, 1])
    for name in STEER_JOINTS:           # road-wheel steer about the vertical, + left
        assert (movable[name].type, list(movable[name].axis)) == ('revolute', [0, 0, 1])
    for name in WHEEL_JOINTS:           # spin about the axle (y), + rolling forward
        assert (movable[name].type, list(movable[name].axis)) == ('continuous', [0, 1, 0])
    assert robot.get_root() == 'base_link'


@pytest.mark.parametrize('vehicle', VEHICLES)
def test_wheels_stand_on_the_ground_at_design_ride_height(vehicle):
    """At zero joint values each undeformed tire circle reaches below the design ground plane
    (z = 0 of the design frame, -cg_z in base_link) by its static deflection, 0 to 5 cm (a
    loaded passenger-car tire: ~1.5-3 cm; a sign or mirror error in the wheel placement would
    be off by tens of centimetres)."""
    cfg = load_vehicle_config(vehicle)
    robot = _parse(urdf(cfg))
    links = {link.name: link for link in robot.links}
    ground_z = -cfg['chassis']['cg'][2]
    sides = set()
    for name in SUSPENSION_JOINTS:
        joint = robot.joint_map[name]
        corner = name[:-len('_suspension')]
        radius = links[f'{corner}_wheel_link'].visual.geometry.radius
        gap = joint.origin.xyz[2] - radius - ground_z
        assert -0.05 < gap < 0.0, (corner, gap)
        sides.add((corner.startswith('front'), joint.origin.xyz[1] > 0, corner.endswith('left')))
    assert all(left_y == left for _, left_y, left in sides)   # left wheels at +y (REP-103)


def test_the_default_car_has_the_wheelbase_and_track_of_its_file_header():
    """sedan_macpherson is documented as wheelbase 2.70 m, track 1.50 m (its YAML header):
    the URDF places the wheels accordingly (1 mm)."""
    robot = _parse(urdf('sedan_macpherson'))
    xyz = {name[:-len('_suspension')]: robot.joint_map[name].origin.xyz for name in SUSPENSION_JOINTS}
    assert xyz['front_left'][0] - xyz['rear_left'][0] == pytest.approx(2.70, abs=1e-3)
    assert xyz['front_left'][1] - xyz['front_right'][1] == pytest.approx(1.50, abs=1e-3)


def test_the_imu_link_is_a_fixed_child_of_base_link_at_the_configured_imu_point():
    cfg = load_vehicle_config('sedan_macpherson')
    cfg['imu']['position'] = [-0.5, 0.1, 0.7]         # off the CG, so the offset shows
    robot = _parse(urdf(cfg, imu_frame='imu'))
    joint = robot.joint_map['imu_joint']
    assert (joint.type, joint.parent, joint.child) == ('fixed', 'base_link', 'imu')
    assert joint.origin.xyz == pytest.approx([-0.5 + 0.993, 0.1, 0.7 - 0.58], abs=1e-12)
    frame = fixed_frames(cfg, imu_frame='imu')[0]
    assert frame.child == 'imu' and frame.translation == pytest.approx(joint.origin.xyz, abs=1e-12)
    assert {j.child for j in robot.joints if j.type == 'fixed'} == {f.child for f in fixed_frames(cfg, imu_frame='imu')}


def test_cli_writes_the_urdf_and_refuses_an_unknown_vehicle_in_one_line(tmp_path):
    out = tmp_path / 'car.urdf'
    done = subprocess.run([sys.executable, '-m', 'vehicle_sim.cli', 'urdf', 'sedan_double_wishbone',
                           '--out', str(out)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert out.read_text() == urdf('sedan_double_wishbone')
    bad = subprocess.run([sys.executable, '-m', 'vehicle_sim.cli', 'urdf', 'no_such_car'],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and bad.stdout == ''
    assert len(bad.stderr.strip().splitlines()) == 1 and 'no_such_car' in bad.stderr
