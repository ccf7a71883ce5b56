"""Scheduling of the node's stepping thread and the interpreter settings for its 2 ms loop
(docs/NODE.md, Timing). No ROS: the node passes its settings, the stepper's clock and a
warning function."""
import gc
import sys

from vehicle_sim import rt
from vehicle_sim.stepper import WallClock


def set_scheduling(settings, clock, warn):
    """The best scheduling the OS grants, for the calling thread; returns what is in force
    (the node's `timing_mechanism`: start-up log, /diagnostics, timing report).

    1 us timer slack (its sleeps end on time); SCHED_FIFO with sleeps to absolute deadlines
    (clock_nanosleep TIMER_ABSTIME) and fifo_spin_margin where realtime_priority > 0 or -1
    (auto) and it is allowed; otherwise a short EEVDF slice (sched_slice; unprivileged, Linux
    >= 6.12) so that the thread preempts a busy one when it wakes instead of waiting up to a
    default slice (1.5 ms on 2 cores), with the sleep + spin_margin spin."""
    s = settings
    prio = s.realtime_priority
    if prio < 0:
        prio = rt.AUTO_FIFO_PRIORITY if rt.fifo_allowed(rt.AUTO_FIFO_PRIORITY) else 0
    done = []
    for what, call in (('timer slack', lambda: rt.set_timer_slack(1000)),
                       ('cpu_affinity', (lambda: rt.set_affinity(s.cpu_affinity))
                        if s.cpu_affinity >= 0 else None)):
        if call is not None:
            try:
                done.append(call())
            except (OSError, AttributeError, ValueError) as exc:
                warn(f'stepping thread: {what} refused ({exc})')
    fifo = False
    if prio > 0:
        try:
            done.append(rt.set_fifo(prio))
            fifo = True
        except (OSError, AttributeError) as exc:
            warn(f'stepping thread: SCHED_FIFO {prio} refused ({exc}); normal scheduling')
    if fifo and isinstance(clock, WallClock):
        clock.sleep_abs = rt.absolute_sleeper()
        clock.spin_margin = s.fifo_spin_margin
        done.append(('absolute clock_nanosleep' if clock.sleep_abs else 'sleep')
                    + f', spin {clock.spin_margin * 1e3:g} ms')
    else:
        if s.sched_slice > 0.0:
            try:
                done.append(rt.set_fair_slice(s.sched_slice))
            except (OSError, AttributeError) as exc:
                warn(f'stepping thread: sched_slice refused ({exc})')
        done.append(f'sleep + spin {s.spin_margin * 1e3:g} ms')
    return '; '.join(done)


def spin_margin_adjustable(clock):
    """The run-time spin_margin applies to the wall clock of normal scheduling only (under
    SCHED_FIFO the clock spins fifo_spin_margin)."""
    return isinstance(clock, WallClock) and clock.sleep_abs is None


def tune_runtime():
    """GIL switch interval and GC settings for the 2 ms loop (see docs/NODE.md).

    Measured (8 s, real model, recording): default thresholds (700) ran 12 young collections,
    up to 2.6 ms each, at random points of the loop. Now the stepping thread collects in its
    slack time (Stepper: gen 0-1 every second, all every minute) and the automatic
    thresholds are a rarely reached safety net."""
    sys.setswitchinterval(0.0005)       # another thread holds the GIL at most ~0.5 ms
    gc.collect()
    gc.freeze()                         # startup objects out of the collector's way
    gc.set_threshold(50000, 50, 1000)
