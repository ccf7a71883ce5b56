"""Actuator dynamics (opt-in): the driver's commands -> the inputs in force for a step.

Three channels, in the order of the model's inputs: steering-wheel angle (rad; a
steer-by-wire / EPS position servo), throttle (0..1; the engine's torque response) and
brake (0..1; the brake pressure build-up). Each channel is a dead time T_d followed by
a first-order lag with a rate limit:

    y'(t) = sat_r((u(t - T_d) - y(t)) / tau)        (sat_r clips to [-r, r])

tau = 0 leaves the rate limit alone (y follows u at rate r), r = inf the lag alone,
tau = 0 and r = inf with T_d = 0 is the exact plant (the default: ``act_on`` is 0 and
this stage does not run). The equation holds for any step: over a step the delayed
command is constant (commands are held for a step), so ``lag_rate`` integrates it
exactly (a linear ramp at rate r while the error exceeds r tau, then the exponential).
The dead time is a delay line in the model's data (``act_line``, a ring buffer advanced
once per step), so a delay is a whole number of steps (T_d / h rounded; VehicleModel
refuses more than N_DELAY - 1). The lag's state y is the model's ``inputs`` (what the
derivative reads); the commands are ``command`` and stay what is logged as applied, so a
replay of the applied inputs runs the same actuators and is bit-identical.
The position at the end of the step is in force during the step, as an unlagged
command is. Units: those of the channel (rad, pedal fraction) and s.
"""

from __future__ import annotations

import math

from .jit import jit

N_DELAY = 1024          # delay-line length: a dead time of up to N_DELAY - 1 steps
CHANNELS = ("steering", "throttle", "brake")


@jit
def lag_rate(y, u, tau, rate, h):
    """y after h of y' = sat_rate((u - y) / tau), u held (exact)."""
    e = u - y
    if e == 0.0:
        return y
    s = 1.0 if e > 0.0 else -1.0
    a = abs(e)
    if tau > 0.0:
        knee = rate * tau                 # |error| above which the rate limit binds
        if a > knee:
            t_ramp = (a - knee) / rate
            if t_ramp >= h:
                return y + s * rate * h
            h -= t_ramp
            a = knee
        return u - s * a * math.exp(-h / tau)
    if rate * h >= a:
        return u
    return y + s * rate * h


@jit
def actuate(p, d):
    """Advance the delay lines and the lags by one step: d.command -> d.inputs; marks the
    inputs dirty (the step re-evaluates f(x_n)) when an actuator moved."""
    head = (d.act_head + 1) % N_DELAY
    d.act_head = head
    for c in range(3):
        d.act_line[c, head] = d.command[c]
        u = d.act_line[c, (head - p.act_delay[c]) % N_DELAY]
        y = lag_rate(d.inputs[c], u, p.act_tau[c], p.act_rate[c], p.h)
        if y != d.inputs[c]:
            d.inputs[c] = y
            d.inputs_dirty = True


@jit
def actuators_reset(d):
    """At rest at the current commands: the delay lines hold them (the history before t = 0)."""
    d.act_head = 0
    for c in range(3):
        d.inputs[c] = d.command[c]
        for i in range(N_DELAY):
            d.act_line[c, i] = d.command[c]


def write_params(p, config, step):
    """act_on, act_delay (steps), act_tau, act_rate from the config's ``actuators`` section
    (docs/CONFIG.md); ValueError for a dead time beyond the delay line."""
    section = config.get("actuators") or {}
    on = False
    for c, name in enumerate(CHANNELS):
        ch = section.get(name) or {}
        dead = float(ch.get("dead_time") or 0.0)
        tau = float(ch.get("time_constant") or 0.0)
        rate = ch.get("rate_limit")
        rate = math.inf if rate is None else float(rate)
        n = int(round(dead / step))
        if n > N_DELAY - 1:
            raise ValueError(f"actuators.{name}.dead_time: {dead:g} s is {n} steps of {step:g} s; "
                             f"the delay line holds at most {N_DELAY - 1}")
        p.act_delay[c], p.act_tau[c], p.act_rate[c] = n, tau, rate
        on = on or n > 0 or tau > 0.0 or math.isfinite(rate)
    p.act_on = on
    return on
