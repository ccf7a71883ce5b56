"""`vehicle-sim repair BAG...`: make rosbag2 MCAP bags left incomplete complete and true.

A recorder that was killed (SIGKILL of the node and its writer process) or that hit a full
disk leaves a bag marked incomplete (recording.writer.bag_status); `replay` and `play`
refuse it and name this command. It keeps every complete record (everything up to the last
flush), writes summary, footer and a metadata.yaml whose counts are the file's, and keeps the
run setup (custom_data). A complete bag is left untouched. Needs free space for one copy.
Exit codes: 0 every bag is complete now, 2 a bag could not be repaired (one line each).
"""
import sys
from pathlib import Path


def add_arguments(parser):
    parser.add_argument('bags', nargs='+', metavar='BAG', help='rosbag2 MCAP bag directory or .mcap file')


def main(args):
    from vehicle_sim.recording.writer import bag_status, repair
    from vehicle_sim.replay.errors import one_line
    rc = 0
    for bag in args.bags:
        path = Path(bag)
        try:
            if not path.exists():
                raise FileNotFoundError('no such file or directory')
            problem = bag_status(path)
            kept = repair(path)
        except (OSError, ValueError, KeyError, TypeError) as err:
            detail = getattr(err, 'strerror', None) or one_line(err)
            print(f'vehicle-sim repair: error: {bag}: {detail}', file=sys.stderr)
            rc = 2
            continue
        if problem is None:
            print(f'{bag}: complete ({kept} messages), left as it was')
        else:
            print(f'{bag}: repaired ({problem}): {kept} messages kept')
    return rc
