"""`vehicle-sim urdf VEHICLE [--out FILE]`: the URDF of a vehicle file (vehicle_sim.robot_description).

Exit code 0 when written, 2 when the vehicle file cannot be loaded or FILE cannot be written.
"""
import sys

from msg_adapters.names import BASE_FRAME, IMU_FRAME, REAR_AXLE_FRAME


def add_arguments(parser):
    parser.add_argument('vehicle', metavar='VEHICLE', help='vehicle config name or path')
    parser.add_argument('--out', metavar='FILE', help='write the URDF here (default: stdout)')
    parser.add_argument('--base-frame', default=BASE_FRAME, help='root link (default: %(default)s)')
    parser.add_argument('--imu-frame', default=IMU_FRAME, help='IMU link (default: %(default)s)')
    parser.add_argument('--rear-axle-frame', default=REAR_AXLE_FRAME,
                        help='link on the ground under the rear-axle centre (default: %(default)s)')


def main(args):
    from vehicle_sim.model.config import VehicleConfigError
    from vehicle_sim.robot_description import urdf
    try:
        text = urdf(args.vehicle, base_frame=args.base_frame, imu_frame=args.imu_frame,
                    rear_axle_frame=args.rear_axle_frame)
    except (VehicleConfigError, OSError) as err:
        print(f'vehicle-sim urdf: error: {err}', file=sys.stderr)
        return 2
    if not args.out:
        sys.stdout.write(text)
        return 0
    try:
        with open(args.out, 'w', encoding='utf-8') as f:
            f.write(text)
    except OSError as err:
        print(f'vehicle-sim urdf: error: cannot write {args.out}: {err.strerror}', file=sys.stderr)
        return 2
    print(f'wrote {args.out}', file=sys.stderr)
    return 0
