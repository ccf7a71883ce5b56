"""The real-time stepping loop of the live plant, without ROS: absolute deadlines, bounded
catch-up, dropped steps, drift, pauses, tick statistics and the once-a-second slack jobs.

The loop only sees a clock (`now()`, `sleep_until(deadline)`) and a tick callable, so every
timing rule is tested exactly with a fake clock (test/test_stepper.py); the node
(vehicle_sim.node) runs it on the wall clock in its stepping thread.

Time grid: tick k is due at start + k * step_size. A tick that starts late by `late` s runs
every step whose deadline has passed (due = 1 + floor(late / h)), at most
`max_catchup_steps`; the rest are dropped (counted) and the grid stays where it was.

Drift (simulated minus wall time, pauses excluded) is taken at the latest tick once its steps
are done: drift = steps_run * h - (tick - start - paused). On the grid that is
-(late - (due - 1) * h), i.e. minus the part of the lateness not caught up, then minus the
dropped steps and the steps the plant did not run (diverged).
"""
import threading
import time

import numpy as np


class WallClock:
    """time.perf_counter, sleeping to an absolute deadline: sleep until `spin_margin` s
    before it (the kernel's wake-up is coarse), then spin the rest. With `sleep_abs` (a
    clock_nanosleep TIMER_ABSTIME on the same clock, vehicle_sim.rt.absolute_sleeper) the
    sleep targets the deadline itself; under SCHED_FIFO the wake-up is prompt enough to need
    no spin (spin_margin 0)."""

    def __init__(self, spin_margin=0.0003, sleep_abs=None):
        self.spin_margin = float(spin_margin)
        self.sleep_abs = sleep_abs
        self.now = time.perf_counter

    def sleep_until(self, deadline):
        now = self.now
        wake = deadline - self.spin_margin
        if self.sleep_abs is not None:
            if wake > now():
                self.sleep_abs(wake)
        else:
            remaining = wake - now()
            if remaining > 0.0:
                time.sleep(remaining)
        while now() < deadline:
            pass


class VirtualClock:
    """Simulated time only: sleep_until jumps to the deadline at once. The plant then runs as
    fast as the CPU allows (run_mode 'fast' with real_time_factor 0), one step per tick, on
    time by construction. Tests script it (test/fake_clock.py)."""

    def __init__(self, start=0.0):
        self.t = float(start)

    def now(self):
        return self.t

    def sleep_until(self, deadline):
        if deadline > self.t:
            self.t = deadline


class ScaledClock:
    """Wall time x `factor` (run_mode 'fast' with real_time_factor = factor): one simulated
    second per 1/factor s of wall clock; sleeps, no spin (the grid is coarse in wall time)."""

    def __init__(self, factor):
        if not factor > 0.0:
            raise ValueError(f'real_time_factor must be > 0, got {factor!r}')
        self.factor = float(factor)
        self._t0 = time.perf_counter()

    def now(self):
        return (time.perf_counter() - self._t0) * self.factor

    def sleep_until(self, deadline):
        remaining = (deadline - self.now()) / self.factor
        if remaining > 0.0:
            time.sleep(remaining)


class LockstepClock(VirtualClock):
    """Simulated time that advances only as far as it was granted (run_mode 'lockstep'):
    grant() allows one more control period (the plant received the command for it, or a step
    request), sleep_until(deadline) waits until the deadline is granted. wake() (the stepper's
    stop) ends a wait at once."""

    def __init__(self, control_period, start=0.0):
        super().__init__(start)
        self.control_period = float(control_period)
        self.horizon = float(start)     # granted up to here (s)
        self.granted = 0
        self._cond = threading.Condition()
        self._woken = False

    def grant(self, periods=1):
        with self._cond:
            self.horizon += periods * self.control_period
            self.granted += periods
            self._cond.notify_all()

    def wake(self):
        with self._cond:
            self._woken = True
            self._cond.notify_all()

    def sleep_until(self, deadline):
        # 1 ns of slack: the horizon is a float sum of periods, the deadline one of steps
        with self._cond:
            while self.horizon < deadline - 1e-9 and not self._woken:
                self._cond.wait(0.5)
            if not self._woken:
                self.t = max(self.t, deadline)


class TickStats:
    """Per-tick timing samples in preallocated ring buffers (seconds)."""

    def __init__(self, capacity=1 << 19):
        self.capacity = capacity
        self.period = np.zeros(capacity)     # tick start - previous tick start
        self.late = np.zeros(capacity)       # tick start - its deadline
        self.work = np.zeros(capacity)       # time spent stepping + publishing in the tick
        self.at = np.zeros(capacity)         # tick start since the stepping began
        self.n = 0

    def add(self, period, late, work, at):
        i = self.n % self.capacity
        self.period[i] = period
        self.late[i] = late
        self.work[i] = work
        self.at[i] = at
        self.n += 1

    def last(self, field):
        """The newest sample of `field` ('period', 'late', 'work', 'at')."""
        return float(getattr(self, field)[(self.n - 1) % self.capacity]) if self.n else 0.0

    def save(self, path):
        """All retained samples as .npz (period, late, work, at), for timing analysis."""
        start = max(0, self.n - self.capacity)
        idx = np.arange(start, self.n) % self.capacity
        np.savez_compressed(path, period=self.period[idx], late=self.late[idx],
                            work=self.work[idx], at=self.at[idx])

    def since(self, start):
        """Arrays (period, late, work) for ticks start..n-1 (at most `capacity`)."""
        start = max(start, self.n - self.capacity)
        idx = np.arange(start, self.n) % self.capacity
        return self.period[idx], self.late[idx], self.work[idx]


class Stepper:
    """Runs `tick(n) -> (steps_run, keep_going)` on the time grid of `step_size` s.

    tick(n) is asked to run n model steps (n >= 1, catch-up included) and says how many it
    ran (fewer when paused, diverged or cut short) and whether the loop goes on. `slack_job()`
    (-> keep_going) runs once a second in the slack before the next deadline, or late by a
    second when there is never slack. `max_catchup_steps` may be changed while running.
    """

    SLACK_NEEDED = 0.0012     # s before the next deadline for the slack job to start

    def __init__(self, step_size, tick, clock=None, max_catchup_steps=250, slack_job=None,
                 stats=None):
        self.step_size = float(step_size)
        self.tick = tick
        self.clock = clock or WallClock()
        self.max_catchup_steps = int(max_catchup_steps)
        self.slack_job = slack_job
        self.stats = stats or TickStats()
        self.stop_event = threading.Event()
        self.start_time = None        # clock time the stepping began
        self.last_tick = None         # clock time of the latest tick whose steps are done
        self.steps_run = 0            # steps run (drift reference)
        self.overruns = 0             # ticks that started >= one period late
        self.dropped_steps = 0        # steps skipped beyond the catch-up bound
        self.slack_jobs = 0
        self.next_deadline = None     # clock time the next tick is due
        self._paused_total = 0.0
        self._paused_since = None
        self._pause_lock = threading.Lock()

    # -- pauses (called from any thread) ----------------------------------------------------
    def set_paused(self, paused):
        """Start or end a pause (wall time not counted in the drift). Idempotent."""
        with self._pause_lock:
            now = self.clock.now()
            if paused and self._paused_since is None:
                self._paused_since = now
            elif not paused and self._paused_since is not None:
                self._paused_total += now - self._paused_since
                self._paused_since = None

    def paused_time(self, t):
        """Clock time spent paused up to clock time t, s."""
        with self._pause_lock:
            since = self._paused_since
            return self._paused_total + ((t - since) if since is not None and t > since else 0.0)

    # -- figures ------------------------------------------------------------------------------
    def drift(self):
        """Simulated minus wall time at the latest tick, s (module docstring)."""
        tick = self.last_tick
        if self.start_time is None or tick is None:
            return 0.0
        return self.steps_run * self.step_size - (tick - self.start_time - self.paused_time(tick))

    def time_to_deadline(self):
        """Clock time left before the next tick is due, s (for work done in the slack)."""
        return 0.0 if self.next_deadline is None else self.next_deadline - self.clock.now()

    def elapsed(self):
        """Clock time since the stepping began, s (0 before)."""
        return 0.0 if self.start_time is None else self.clock.now() - self.start_time

    # -- the loop -------------------------------------------------------------------------------
    def stop(self):
        self.stop_event.set()
        wake = getattr(self.clock, 'wake', None)
        if wake is not None:          # a clock that waits for permission (lockstep)
            wake()

    def run(self):
        """The loop; returns when stop() was called or a tick/slack job said to stop."""
        h = self.step_size
        clock = self.clock
        now = clock.now
        stats = self.stats
        self.start_time = start = now()
        deadline = start + h
        prev_tick = None
        next_slack_job = start + 1.0
        while not self.stop_event.is_set():
            clock.sleep_until(deadline)
            if self.stop_event.is_set():     # stopped during the wait: no further tick
                break
            tick = now()
            late = tick - deadline
            due = 1 + int(late / h)          # steps whose deadline has passed
            if due > 1:
                self.overruns += 1
            n = min(due, self.max_catchup_steps)
            if due > n:
                self.dropped_steps += due - n
            deadline += due * h              # stay on the original time grid
            self.next_deadline = deadline
            ran, keep_going = self.tick(n)
            self.steps_run += ran
            stats.add(0.0 if prev_tick is None else tick - prev_tick, late, now() - tick, tick - start)
            prev_tick = self.last_tick = tick    # the steps of this tick are done (drift)
            if not keep_going:
                break
            if self.slack_job is not None and tick >= next_slack_job and (
                    deadline - now() > self.SLACK_NEEDED or tick > next_slack_job + 1.0):
                self.slack_jobs += 1
                next_slack_job += 1.0
                if not self.slack_job():
                    break
