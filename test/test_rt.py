"""Scheduling helpers of the stepping thread (vehicle_sim.rt), checked through /proc."""
import sys
import threading
from pathlib import Path

import pytest

from vehicle_sim import rt

pytestmark = pytest.mark.skipif(not sys.platform.startswith('linux'), reason='Linux scheduling')


def _in_thread(fn):
    """Run fn in a fresh thread (leaves pytest's own thread alone); returns (result, /proc text)."""
    out = {}

    def body():
        try:
            out['result'] = fn()
        except OSError as exc:
            out['error'] = exc
        tid = threading.get_native_id()
        out['sched'] = Path(f'/proc/self/task/{tid}/sched').read_text()
        out['slack'] = rt.timer_slack()
    t = threading.Thread(target=body)
    t.start()
    t.join()
    return out


def _sched_field(text, name):
    for line in text.splitlines():
        if line.split(':')[0].strip() == name:
            return line.split(':')[1].strip()
    return None


def test_timer_slack_is_set():
    out = _in_thread(lambda: rt.set_timer_slack(1000))
    assert 'error' not in out and out['slack'] == 1000
    assert rt.timer_slack() != 1000                             # only the thread that asked


def test_fair_slice_is_set_where_the_kernel_has_it():
    out = _in_thread(lambda: rt.set_fair_slice(0.0002))
    if 'error' in out or _sched_field(out['sched'], 'se.slice') is None:
        pytest.skip(f"no EEVDF custom slices here ({out.get('error')})")
    assert int(_sched_field(out['sched'], 'se.slice')) == 200_000
    assert _sched_field(out['sched'], 'policy') == '0'          # still SCHED_OTHER
