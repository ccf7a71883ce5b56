"""Helper module (no tests): a scripted clock for vehicle_sim.stepper.Stepper.

FakeClock.now() is a number the test controls. sleep_until(deadline) jumps to the deadline,
plus the wake-up lateness scripted for that tick (`late={tick_index: seconds}`), then runs the
actions scripted for that tick (`actions={tick_index: callable}`), e.g. a pause, a stop, a
context shutdown. Tick indices count the sleeps, from 0. Nothing sleeps for real.
"""


from vehicle_sim.stepper import VirtualClock


class FakeClock(VirtualClock):
    def __init__(self, start=100.0, late=None, actions=None):
        super().__init__(start)
        self.late = dict(late or {})
        self.actions = dict(actions or {})
        self.sleeps = 0

    def advance(self, seconds):
        """Time passing inside a tick (the work of stepping and publishing)."""
        self.t += seconds

    def sleep_until(self, deadline):
        k = self.sleeps
        self.sleeps += 1
        self.t = max(self.t, deadline) + self.late.get(k, 0.0)
        action = self.actions.get(k)
        if action is not None:
            action()
