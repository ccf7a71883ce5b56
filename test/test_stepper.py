"""The real-time loop (vehicle_sim.stepper.Stepper) on a scripted clock: deadlines, catch-up,
dropped steps, drift, pauses, divergence, stop ordering and slack jobs, asserted exactly.

Tolerance 1 ns: the clock (near 100 s, like perf_counter) and the grid are floats; each addition
of 2 ms rounds by ~1e-14 s, a few thousand of them stay far below 1 ns, while the smallest effect
tested is 0.3 step = 0.6 ms.
"""
import pytest

from fake_clock import FakeClock
from vehicle_sim.stepper import Stepper

H = 0.002
EXACT = 1e-9


class Plant:
    """A tick callable: runs what it is asked unless told otherwise; stops after `ticks`."""

    def __init__(self, clock, ticks, work=0.0001):
        self.clock = clock
        self.ticks = ticks
        self.work = work
        self.asked = []
        self.stepping = True          # False: paused or diverged, no step runs
        self.cut_short = {}           # tick index -> (steps that ran, keep_going)

    def __call__(self, n):
        k = len(self.asked)
        self.asked.append(n)
        self.clock.advance(self.work * n)
        if k in self.cut_short:
            return self.cut_short[k]
        ran = n if self.stepping else 0
        return ran, k + 1 < self.ticks


def run(ticks, late=None, actions=None, max_catchup_steps=250, slack_job=None, plant_setup=None):
    clock = FakeClock(late=late, actions=actions)
    plant = Plant(clock, ticks)
    if plant_setup:
        plant_setup(plant)
    stepper = Stepper(H, plant, clock=clock, max_catchup_steps=max_catchup_steps,
                      slack_job=slack_job)
    stepper.run()
    return stepper, plant, clock


def test_on_time_ticks_run_one_step_each_and_drift_is_zero():
    st, plant, _ = run(500)
    assert plant.asked == [1] * 500
    assert st.steps_run == 500 and st.overruns == 0 and st.dropped_steps == 0
    assert st.drift() == pytest.approx(0.0, abs=EXACT)
    assert st.stats.n == 500 and st.stats.last('period') == pytest.approx(H, abs=EXACT)


def test_a_late_tick_catches_up_every_step_whose_deadline_passed():
    """Late by 2.3 steps: that tick runs 3 steps and the grid is kept; drift is only the part
    of the lateness not caught up, -0.3 h (the old test's -late formula was wrong here)."""
    st, plant, _ = run(11, late={10: 2.3 * H})
    assert plant.asked[10] == 3 and st.overruns == 1 and st.dropped_steps == 0
    assert st.stats.last('late') == pytest.approx(2.3 * H, abs=EXACT)
    assert st.drift() == pytest.approx(-0.3 * H, abs=EXACT)
    st, plant, _ = run(12, late={10: 2.3 * H})   # the next tick is back on the grid
    assert plant.asked[11] == 1 and st.drift() == pytest.approx(0.0, abs=EXACT)


def test_a_stall_beyond_the_catch_up_bound_drops_steps_and_drift_counts_them():
    """Late by 7.5 steps with a bound of 5: due 8, 5 run, 3 dropped; drift -0.5 h - 3 h, and it
    stays -3 h once back on the grid."""
    st, plant, _ = run(21, late={20: 7.5 * H}, max_catchup_steps=5)
    assert plant.asked[20] == 5 and st.dropped_steps == 3
    assert st.drift() == pytest.approx(-3.5 * H, abs=EXACT)
    st, plant, _ = run(22, late={20: 7.5 * H}, max_catchup_steps=5)
    assert plant.asked[21] == 1 and st.drift() == pytest.approx(-3 * H, abs=EXACT)


def test_the_catch_up_bound_can_change_while_running():
    clock = FakeClock(late={5: 4.5 * H})
    plant = Plant(clock, 6)
    st = Stepper(H, plant, clock=clock, max_catchup_steps=250)
    clock.actions[5] = lambda: setattr(st, 'max_catchup_steps', 2)
    st.run()
    assert plant.asked[5] == 2 and st.dropped_steps == 3


def test_a_tick_cut_short_by_shutdown_counts_the_steps_it_ran():
    """The context goes away mid-tick (its publish fails after 2 of 3 steps ran): the loop
    ends after that tick, and the 2 steps and the tick's time are in the drift."""
    def setup(plant):
        plant.cut_short[30] = (2, False)
    st, plant, _ = run(100, late={30: 2.5 * H}, plant_setup=setup)
    assert len(plant.asked) == 31 and st.steps_run == 30 + 2
    # grid: 30 steps on time, then due 3 at 2.5 h late; 2 ran -> -(0.5 h) - 1 h
    assert st.drift() == pytest.approx(-1.5 * H, abs=EXACT)
    assert st.stats.n == 31


def test_stop_between_ticks_ends_the_loop_before_the_next_tick():
    """stop() (the node's shutdown) during the wait for tick 40: the loop ends when the wait
    does, tick 40 never runs (in lockstep the wait is for a grant that will not come)."""
    clock = FakeClock()
    plant = Plant(clock, 10_000)
    stepper = Stepper(H, plant, clock=clock)
    clock.actions[40] = stepper.stop
    stepper.run()
    assert len(plant.asked) == 40 and stepper.steps_run == 40
    assert stepper.drift() == pytest.approx(0.0, abs=EXACT)


def test_pauses_are_not_counted_as_lag():
    """Paused for 100 ticks (no steps run): the paused wall time is excluded, drift stays 0."""
    clock = FakeClock()
    plant = Plant(clock, 300)
    st = Stepper(H, plant, clock=clock)

    def pause():
        plant.stepping = False
        st.set_paused(True)

    def resume():
        plant.stepping = True
        st.set_paused(False)
    clock.actions[100] = pause
    clock.actions[200] = resume
    st.run()
    assert st.steps_run == 200
    assert st.paused_time(clock.now()) == pytest.approx(100 * H, abs=EXACT)
    assert st.drift() == pytest.approx(0.0, abs=EXACT)


def test_a_diverged_plant_falls_behind_by_every_step_it_does_not_run():
    clock = FakeClock()
    plant = Plant(clock, 150)
    clock.actions[100] = lambda: setattr(plant, 'stepping', False)
    st = Stepper(H, plant, clock=clock)
    st.run()
    assert st.steps_run == 100
    assert st.drift() == pytest.approx(-50 * H, abs=EXACT)


def test_slack_jobs_run_once_a_second_in_the_slack_and_can_stop_the_loop():
    calls = []
    st, _, clock = run(2600, slack_job=lambda: calls.append(1) or True)
    assert len(calls) == 5                 # 5.2 s of ticks with ~1.9 ms slack each
    calls.clear()
    st, plant, _ = run(2600, slack_job=lambda: calls.append(1) or False)
    assert len(calls) == 1 and len(plant.asked) == 501   # stopped at the first slack job


def test_without_slack_the_job_runs_a_second_late_instead_of_never():
    """Each tick's work takes 1.5 ms of the 2 ms: never 1.2 ms of slack, so the job runs once
    it is a second overdue, then once a second (6 s of ticks: at 2, 3, 4, 5 s)."""
    calls = []
    clock = FakeClock()
    plant = Plant(clock, 3000, work=0.0015)
    st = Stepper(H, plant, clock=clock, slack_job=lambda: calls.append(clock.now()) or True)
    st.run()
    assert len(calls) == 4
    assert calls[0] - st.start_time == pytest.approx(2.0 + 0.0015, abs=H)
    assert [b - a for a, b in zip(calls, calls[1:])] == pytest.approx([1.0] * 3, abs=H)
