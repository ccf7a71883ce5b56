"""Robot model of a vehicle file: the URDF the node publishes as robot_description, and the
fixed frames it broadcasts on /tf_static. Plain Python (no ROS imports), so `vehicle-sim urdf`
works without ROS.

Tree (frames REP-103/105, base_link = sprung-mass CG with design-frame axes, as odometry):

    base_link ── imu_link                                  fixed (imu.position - chassis.cg)
      ├─ rear_axle                                         fixed (on the ground under the rear axle)
      └─ <corner>_suspension  prismatic, axis z   -> <corner>_suspension_link
           └─ <corner>_steer  revolute, axis z    -> <corner>_steer_link
                └─ <corner>_wheel  continuous, axis y -> <corner>_wheel_link (the tire)

The joint names are the wheel_states names (msg_adapters.names), and their values mean what
wheel_states publishes: travel of the wheel centre along base_link z (+ bump), road-wheel steer
angle as a rotation about the vertical through the wheel centre (+ left), spin angle about the
wheel's y axis (+ rolling forward). So robot_state_publisher fed with wheel_states draws wheels
that bounce, steer and spin by the model's values. Display geometry, not the linkage: the
real kingpin axis, the travel path's small x/y motion, static toe and camber are not drawn.

The body is a box, schematic and derived from the file (the YAML has no body dimensions):
wheelbase + one tire diameter long, track - tire width - 0.1 m wide (the wheels stay visible
outside it), from the lowest wheel-centre height up to as far above the CG as that is below it.
The chassis <inertial> is the file's sprung mass and inertia about the CG.
"""
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from msg_adapters.names import (BASE_FRAME, CORNERS, IMU_FRAME, REAR_AXLE_FRAME, STEER_JOINTS,
                                SUSPENSION_JOINTS, WHEEL_JOINTS)

UNSTEERED_STEER_LIMIT = 0.1     # rad: display range for the toe change of an unsteered axle
BODY_WHEEL_CLEARANCE = 0.05     # m, between the body box side and the inner tire face


@dataclass(frozen=True)
class WheelGeometry:
    corner: str
    center: tuple        # wheel centre at design ride height, in base_link, m
    radius: float        # unloaded tire radius, m
    width: float         # tire width, m
    travel_limits: tuple  # (lower, upper) wheel-centre travel, m (+ bump)
    steer_limits: tuple   # (lower, upper) road-wheel steer, rad


@dataclass(frozen=True)
class FixedFrame:
    parent: str
    child: str
    translation: tuple   # m, in the parent frame
    rotation: tuple      # quaternion x, y, z, w


def _config(vehicle):
    if isinstance(vehicle, dict):
        return vehicle
    from .model.config import load_vehicle_config
    return load_vehicle_config(vehicle)


def wheel_geometry(vehicle):
    """The four WheelGeometry of a vehicle (name, path or loaded config), corner order."""
    cfg = _config(vehicle)
    cg = cfg['chassis']['cg']
    wheels = []
    for corner in CORNERS:
        axle = cfg['axles'][corner.split('_')[0]]
        susp = axle['suspension']
        x, y, z = susp['hardpoints']['wheel_center']          # left side, design frame
        y = y if corner.endswith('left') else -y
        lo, hi = susp['travel_range']
        if susp['type'] == 'solid_axle':                      # travel = bounce +- roll * half track
            rlo, rhi = susp['roll_range']
            half_track = abs(y)
            lo, hi = lo + rlo * half_track, hi + rhi * half_track
        steer = (tuple(susp['steer_range']) if axle['steered']
                 else (-UNSTEERED_STEER_LIMIT, UNSTEERED_STEER_LIMIT))
        wheels.append(WheelGeometry(
            corner, (x - cg[0], y - cg[1], z - cg[2]), float(axle['tire']['unloaded_radius']),
            float(axle['tire']['width']), (float(lo), float(hi)), (float(steer[0]), float(steer[1]))))
    return tuple(wheels)


def fixed_frames(vehicle, base_frame=BASE_FRAME, imu_frame=IMU_FRAME,
                 rear_axle_frame=REAR_AXLE_FRAME):
    """Frames rigidly attached to base_link (for /tf_static and the URDF), base_link axes:
    - imu_frame at the configured IMU point;
    - rear_axle_frame on the design ground plane under the midpoint of the rear wheel centres
      (body-fixed: at design ride height on the ground; Autoware's base_link, the point where
      Ackermann/pure-pursuit controllers measure speed and path)."""
    cfg = _config(vehicle)
    cg = cfg['chassis']['cg']
    identity = (0.0, 0.0, 0.0, 1.0)
    imu = tuple(float(a - b) for a, b in zip(cfg['imu']['position'], cg))
    rear_x = cfg['axles']['rear']['suspension']['hardpoints']['wheel_center'][0]
    rear_axle = (float(rear_x - cg[0]), float(-cg[1]), float(-cg[2]))
    return (FixedFrame(base_frame, imu_frame, imu, identity),
            FixedFrame(base_frame, rear_axle_frame, rear_axle, identity))


def body_box(vehicle):
    """(centre, size) of the schematic body box in base_link, m (see the module docstring)."""
    cfg = _config(vehicle)
    wheels = wheel_geometry(cfg)
    xs = [w.center[0] for w in wheels]
    radius = max(w.radius for w in wheels)
    length = max(xs) - min(xs) + 2.0 * radius
    width = min(2.0 * abs(w.center[1]) - w.width for w in wheels) - 2.0 * BODY_WHEEL_CLEARANCE
    bottom = min(w.center[2] for w in wheels)          # base_link z of the lowest wheel centre
    height = 2.0 * -bottom                              # up to as far above the CG as below it
    centre = ((max(xs) + min(xs)) / 2.0, 0.0, bottom + height / 2.0)
    return centre, (length, width, height)


def _f(v):
    return f'{float(v):.9g}'       # nm / nrad: exact enough, and readable


def _xyz(v):
    return ' '.join(_f(a) for a in v)


def _origin(parent, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)):
    return ET.SubElement(parent, 'origin', xyz=_xyz(xyz), rpy=_xyz(rpy))


def _rpy(quat):
    x, y, z, w = quat
    return (math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
            math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))),
            math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _material(parent, name, rgba):
    ET.SubElement(ET.SubElement(parent, 'material', name=name), 'color', rgba=rgba)


def _joint(robot, name, kind, parent, child, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0),
           axis=None, limits=None):
    j = ET.SubElement(robot, 'joint', name=name, type=kind)
    _origin(j, xyz, rpy)
    ET.SubElement(j, 'parent', link=parent)
    ET.SubElement(j, 'child', link=child)
    if axis is not None:
        ET.SubElement(j, 'axis', xyz=_xyz(axis))
    if limits is not None:     # display ranges; effort/velocity are not limits of the model
        ET.SubElement(j, 'limit', lower=_f(limits[0]), upper=_f(limits[1]), effort='0', velocity='0')
    return j


def urdf(vehicle, base_frame=BASE_FRAME, imu_frame=IMU_FRAME, rear_axle_frame=REAR_AXLE_FRAME):
    """URDF (XML string) of a vehicle: name, path or loaded config."""
    cfg = _config(vehicle)
    robot = ET.Element('robot', name=cfg['name'])
    robot.append(ET.Comment(f' generated by `vehicle-sim urdf {cfg["name"]}` from the vehicle file;'
                            ' joint names = vehicle_sim wheel_states '))
    _material(robot, 'body', '0.15 0.35 0.75 0.8')
    _material(robot, 'tire', '0.1 0.1 0.1 1.0')

    base = ET.SubElement(robot, 'link', name=base_frame)
    centre, size = body_box(cfg)
    visual = ET.SubElement(base, 'visual')
    _origin(visual, centre)
    ET.SubElement(ET.SubElement(visual, 'geometry'), 'box', size=_xyz(size))
    ET.SubElement(visual, 'material', name='body')
    inertial = ET.SubElement(base, 'inertial')
    _origin(inertial)
    ET.SubElement(inertial, 'mass', value=_f(cfg['chassis']['mass']))
    inertia = cfg['chassis']['inertia']
    ET.SubElement(inertial, 'inertia', **{k: _f(inertia.get(k, 0.0))
                                          for k in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')})

    for frame in fixed_frames(cfg, base_frame, imu_frame, rear_axle_frame):
        ET.SubElement(robot, 'link', name=frame.child)
        _joint(robot, f'{frame.child}_joint', 'fixed', frame.parent, frame.child,
               frame.translation, _rpy(frame.rotation))

    for wheel, suspension, steer, spin in zip(wheel_geometry(cfg), SUSPENSION_JOINTS,
                                              STEER_JOINTS, WHEEL_JOINTS):
        suspension_link, steer_link, wheel_link = (f'{suspension}_link', f'{steer}_link',
                                                   f'{spin}_link')
        ET.SubElement(robot, 'link', name=suspension_link)
        ET.SubElement(robot, 'link', name=steer_link)
        tire = ET.SubElement(robot, 'link', name=wheel_link)
        visual = ET.SubElement(tire, 'visual')
        _origin(visual, rpy=(math.pi / 2.0, 0.0, 0.0))      # URDF cylinders lie along z; the axle is y
        ET.SubElement(ET.SubElement(visual, 'geometry'), 'cylinder',
                      radius=_f(wheel.radius), length=_f(wheel.width))
        ET.SubElement(visual, 'material', name='tire')
        _joint(robot, suspension, 'prismatic', base_frame, suspension_link, wheel.center,
               axis=(0, 0, 1), limits=wheel.travel_limits)
        _joint(robot, steer, 'revolute', suspension_link, steer_link, axis=(0, 0, 1),
               limits=wheel.steer_limits)
        _joint(robot, spin, 'continuous', steer_link, wheel_link, axis=(0, 1, 0))

    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'
