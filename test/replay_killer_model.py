"""replay_fake_model, except that the first model built in a process after the marker file
$VEHICLE_SIM_TEST_KILL_MARKER was removed kills that process (SIGKILL): a worker lost in the
middle of a batch (test_replay_ray.py). The marker is created first, so the retry lives."""
import os
import signal
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from replay_fake_model import make_model as _make_model  # noqa: E402


def make_model(*args, **kwargs):
    marker = os.environ.get('VEHICLE_SIM_TEST_KILL_MARKER')
    if marker and not Path(marker).exists():
        Path(marker).write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return _make_model(*args, **kwargs)
