"""Scheduling helpers for the stepping thread (Linux; each is a no-op elsewhere).

All act on the calling thread and return a short text saying what was done, or raise
OSError when the kernel refuses. None needs privileges except SCHED_FIFO.
"""
import ctypes
import ctypes.util
import functools
import os
import sys

_PR_SET_TIMERSLACK = 29
_PR_GET_TIMERSLACK = 30
_SYS_SCHED_SETATTR = {'x86_64': 314, 'aarch64': 274}.get(os.uname().machine) if hasattr(os, 'uname') else None
_SCHED_NORMAL = 0


class _SchedAttr(ctypes.Structure):
    # struct sched_attr, SCHED_ATTR_SIZE_VER0 (48 bytes), include/uapi/linux/sched/types.h
    _fields_ = [('size', ctypes.c_uint32), ('sched_policy', ctypes.c_uint32),
                ('sched_flags', ctypes.c_uint64), ('sched_nice', ctypes.c_int32),
                ('sched_priority', ctypes.c_uint32), ('sched_runtime', ctypes.c_uint64),
                ('sched_deadline', ctypes.c_uint64), ('sched_period', ctypes.c_uint64)]


@functools.lru_cache(maxsize=1)     # find_library runs ldconfig: once is enough
def _libc():
    if not sys.platform.startswith('linux'):
        return None
    return ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)


def set_timer_slack(ns=1000):
    """Timer slack of this thread (default 50 us): how late the kernel may fire its sleeps."""
    libc = _libc()
    if libc is None:
        return 'timer slack: not Linux'
    if libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), 'prctl(PR_SET_TIMERSLACK)')
    return f'timer slack {ns} ns'


def timer_slack():
    """This thread's timer slack, ns (None where not Linux)."""
    libc = _libc()
    return None if libc is None else int(libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0))


def set_fair_slice(slice_s):
    """Request a short EEVDF slice for this SCHED_OTHER thread (Linux >= 6.12, unprivileged).

    A thread that asks for a slice shorter than the default (0.75 ms x (1 + log2 CPUs))
    gets an earlier virtual deadline when it wakes, so it preempts a CPU hog instead of
    waiting for the hog's slice to end: that is the wake-up latency the 2 ms loop sees
    when both cores are busy. The kernel clamps the value to 0.1..100 ms."""
    libc = _libc()
    if libc is None or _SYS_SCHED_SETATTR is None:
        return 'fair slice: not supported here'
    attr = _SchedAttr(size=ctypes.sizeof(_SchedAttr), sched_policy=_SCHED_NORMAL,
                      sched_nice=os.getpriority(os.PRIO_PROCESS, 0),
                      sched_runtime=int(slice_s * 1e9))
    if libc.syscall(_SYS_SCHED_SETATTR, 0, ctypes.byref(attr), 0) != 0:
        raise OSError(ctypes.get_errno(), 'sched_setattr(SCHED_OTHER, sched_runtime)')
    try:                      # kernels before EEVDF slices accept and ignore sched_runtime
        sched = open('/proc/thread-self/sched', encoding='ascii').read()
    except OSError:
        sched = 'se.slice'
    if 'se.slice' not in sched:
        return 'fair slice: this kernel has no EEVDF slices (request ignored)'
    return f'EEVDF slice {slice_s * 1e3:g} ms'


def set_fifo(priority):
    """SCHED_FIFO at `priority` for this thread (needs CAP_SYS_NICE or an rtprio limit)."""
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    return f'SCHED_FIFO priority {priority}'


def set_normal_scheduling(pid):
    """Process `pid` back to SCHED_OTHER at nice 0 (e.g. a SCHED_IDLE bag writer that must
    finish now). Raises OSError when refused: leaving SCHED_IDLE needs root / CAP_SYS_NICE or an
    RLIMIT_NICE that allows nice 0 (>= 20)."""
    os.sched_setscheduler(pid, os.SCHED_OTHER, os.sched_param(0))
    os.setpriority(os.PRIO_PROCESS, pid, 0)
    return 'SCHED_OTHER nice 0'


def set_idle_scheduling(pid):
    """Process `pid` to SCHED_IDLE: it runs only on a CPU nothing else wants (always allowed)."""
    os.sched_setscheduler(pid, os.SCHED_IDLE, os.sched_param(0))
    return 'SCHED_IDLE'


_CLOCK_MONOTONIC = 1
_TIMER_ABSTIME = 1
AUTO_FIFO_PRIORITY = 10     # realtime_priority -1 (auto): this priority where it is granted


class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


def absolute_sleeper():
    """sleep_abs(t): sleep until CLOCK_MONOTONIC time t (s) with clock_nanosleep(TIMER_ABSTIME):
    the deadline itself, not a duration computed from it (no drift between reading the clock
    and sleeping). None where unavailable, or where time.perf_counter is not CLOCK_MONOTONIC
    (the stepper's clock must be the one slept on)."""
    libc = _libc()
    if libc is None or not hasattr(libc, 'clock_nanosleep'):
        return None
    import time
    if 'CLOCK_MONOTONIC' not in time.get_clock_info('perf_counter').implementation:
        return None
    nanosleep = libc.clock_nanosleep
    ts = _Timespec()
    ref = ctypes.byref(ts)

    def sleep_abs(t):
        sec = int(t)
        ts.tv_sec, ts.tv_nsec = sec, int((t - sec) * 1e9)
        while nanosleep(_CLOCK_MONOTONIC, _TIMER_ABSTIME, ref, None) == 4:   # EINTR: again
            pass
    return sleep_abs


def fifo_allowed(priority):
    """True if this process may use SCHED_FIFO at `priority`: root (CAP_SYS_NICE) or an
    RLIMIT_RTPRIO (limits.conf `rtprio`) of at least that priority."""
    import resource
    if os.geteuid() == 0:
        return True
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    return soft == resource.RLIM_INFINITY or soft >= priority


def set_affinity(cpu):
    """Pin this thread to one CPU (an isolated core, e.g. isolcpus=1)."""
    os.sched_setaffinity(0, {int(cpu)})
    return f'pinned to CPU {int(cpu)}'
