"""Bag replay (lockstep, open loop), comparison against reference outputs, report, playback.

Entry points: `vehicle-sim replay` (vehicle_sim.commands.replay) and `vehicle-sim play`
(vehicle_sim.commands.play); docs/REPLAY.md. Programmatic use::

    from vehicle_sim.replay import ReplayJob, replay_bag, run_batch
    entry = replay_bag(ReplayJob(input='bags/step_steer', output='/tmp/out/step_steer_replay',
                                 label='step_steer', report_dir='/tmp/out'))
    entry['status'], entry['signals_failed']

No ROS participant is created by replay; `play` (player.py) is the only part that starts one.
"""
from .batch import run_batch  # noqa: F401
from .errors import BagError  # noqa: F401
from .pipeline import ReplayJob, replay_bag  # noqa: F401
