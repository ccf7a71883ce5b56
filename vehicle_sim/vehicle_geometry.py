"""Wheelbase, overall steering ratio and steering-wheel lock of a vehicle file, for the motion
command conventions (msg_adapters.motion.VehicleGeometry).

The ratio is not a config field: it follows from steering.pinion_radius and the front
suspension's kinematics (the super-element's loop closure, design ride height): the road-wheel
heading in the ground plane, mean of the two front wheels, per rack travel, at the centre.
"""
import math

import numpy as np


def vehicle_geometry(vehicle, ds=1e-4):
    """msg_adapters.motion.VehicleGeometry of a vehicle (name, YAML path or loaded config)."""
    from msg_adapters.motion import VehicleGeometry
    from vehicle_sim.model.suspension import make_suspension
    from vehicle_sim.robot_description import _config
    cfg = _config(vehicle)
    front, rear = cfg['axles']['front'], cfg['axles']['rear']
    wheelbase = float(front['suspension']['hardpoints']['wheel_center'][0]
                      - rear['suspension']['hardpoints']['wheel_center'][0])
    if not front.get('steered', False):
        raise ValueError('the motion command conventions need a steered front axle')
    kin = make_suspension(front)

    def mean_heading(s):
        headings = []
        for corner in (0, 1):
            rot = np.asarray(kin.pose(corner, 0.0, kin.steer_for_rack(corner, 0.0, s))['rotation'])
            headings.append(math.atan2(rot[1, 0], rot[0, 0]))
        return sum(headings) / 2.0

    gain = (mean_heading(ds) - mean_heading(-ds)) / (2.0 * ds)      # rad per m of rack
    ratio = abs(1.0 / (gain * float(cfg['steering']['pinion_radius'])))
    geometry = VehicleGeometry(wheelbase, ratio, float(cfg['steering']['steering_wheel_lock']))
    geometry.validate()
    return geometry


def motion_options(convention, vehicle, step):
    """CommandInputs keywords a motion convention needs (geometry, step); {} for the others.
    The live node and `vehicle-sim replay` build their adapters with the same ones."""
    from msg_adapters.inputs import MOTION_CONVENTIONS
    if convention not in MOTION_CONVENTIONS:
        return {}
    return {'geometry': vehicle_geometry(vehicle), 'step': float(step)}
