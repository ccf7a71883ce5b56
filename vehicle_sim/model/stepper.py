"""The whole fixed step, compiled: gear selection, the actuators (opt-in, actuators.py),
f(x_n) refresh after an input or gear change, the integrator (Adams-Bashforth 1-3 = euler/ab2/ab3, RK4, AM-PECE), quaternion
projection, divergence check and outputs -- one call per step (``model_step``).

Integrators (paper section 3): every method is "first same as last": f at the new state
is evaluated once at the end of a step and is the first evaluation of the next, so
Euler and AB cost one evaluation per step, AM-PECE two, RK4 four; multistep methods
start with RK4 steps. Real-axis stability limits of h*lambda: Euler -2, AB2 -1,
AB3 -6/11, RK4 -2.785, AM-PECE(3) about -1.3. Units SI.
"""

from __future__ import annotations

import math

from .actuators import actuate, actuators_reset
from .drivers import DRIVER_NONE, driver_stage
from .jit import jit, jit_inline
from .powertrain import gear_update
from .stages import GRAVITY, derivative, quat_matrix

METHOD_AB, METHOD_RK4, METHOD_AM_PECE = 0, 1, 2
MODE_STEP, MODE_RESET, MODE_DERIVATIVE, MODE_BLOCK = 0, 1, 2, 3     # what model_call does
#: state check result codes (VehicleModel turns them into ModelDiverged messages)
OK, NON_FINITE, CHASSIS_SPEED, CHASSIS_RATE, RELATIVE_RATE, FAR_OUT_OF_RANGE = range(6)
FAR_FRACTION = 0.25          # of the fit span beyond which the extrapolated kinematics stop the run


@jit
def project(x, i0, reciprocal):
    """Unit chassis quaternion x[i0:i0+4]."""
    s = x[i0] * x[i0] + x[i0 + 1] * x[i0 + 1] + x[i0 + 2] * x[i0 + 2] + x[i0 + 3] * x[i0 + 3]
    if reciprocal:
        s = 1.0 / math.sqrt(s)
        for i in range(i0, i0 + 4):
            x[i] *= s
    else:
        s = math.sqrt(s)
        for i in range(i0, i0 + 4):
            x[i] /= s


@jit_inline
def rk4(P, D, table, x):
    """Classical RK4 from hist[0] = f(x)."""
    d = D[0]
    h = P[0].h
    k, xs = d.k, d.xs
    n = x.size
    for i in range(n):
        k[0, i] = d.hist[0, i]
        xs[i] = k[0, i] * (0.5 * h) + x[i]
    derivative(P, D, table, xs, k[1])
    for i in range(n):
        xs[i] = k[1, i] * (0.5 * h) + x[i]
    derivative(P, D, table, xs, k[2])
    for i in range(n):
        xs[i] = k[2, i] * h + x[i]
    derivative(P, D, table, xs, k[3])
    for i in range(n):
        x[i] += (h / 6.0) * (((k[0, i] + 2.0 * k[1, i]) + 2.0 * k[2, i]) + k[3, i])
    project(x, P[0].x_p, False)


@jit_inline
def push(P, D, table, x):
    """Shift the derivative history and evaluate f at the new state into hist[0]."""
    d = D[0]
    order = P[0].order
    for j in range(order - 1, 0, -1):
        for i in range(x.size):
            d.hist[j, i] = d.hist[j - 1, i]
    derivative(P, D, table, x, d.hist[0])
    d.hist_count = min(d.hist_count + 1, order)


@jit_inline
def integrate(P, D, table):
    """One step of the model's method on D.x (hist[0] = f(x_n) on entry and on exit)."""
    p = P[0]
    d = D[0]
    x = d.x
    n = x.size
    if d.hist_count < p.order or p.method == METHOD_RK4:
        rk4(P, D, table, x)
    elif p.method == METHOD_AB:
        c = p.ab_coef[p.order - 1]
        for i in range(n):
            acc = 0.0
            for j in range(p.order):
                acc += c[j] * d.hist[j, i]
            x[i] += acc
        project(x, p.x_p, True)
    else:                                    # AM-PECE: AB3 predictor, AM3 corrector
        c = p.ab3
        h = p.h
        for i in range(n):
            d.x0[i] = x[i]
            x[i] += h * (c[0] * d.hist[0, i] + c[1] * d.hist[1, i] + c[2] * d.hist[2, i])
        project(x, P[0].x_p, False)
        derivative(P, D, table, x, d.fp)
        a = p.am3
        for i in range(n):
            x[i] = d.x0[i] + h * (a[0] * d.fp[i] + (a[1] * d.hist[0, i] + a[2] * d.hist[1, i] + a[3] * d.hist[2, i]))
        project(x, P[0].x_p, False)
    push(P, D, table, x)


@jit_inline
def start(P, D, table):
    """Forget the history and evaluate f at the current state (reset)."""
    d = D[0]
    d.hist_count = 0
    d.x_eval_valid = False
    derivative(P, D, table, d.x, d.hist[0])
    d.hist_count = 1


@jit_inline
def reset_step(P, D, table):
    """After the state is reset: gearbox reset and the gear for the initial speed, inputs
    as evaluated, f(x_0) (history restarted) and the outputs at t = 0."""
    p = P[0]
    d = D[0]
    d.gear = 0
    d.gear_fresh = True
    d.since_shift = math.inf
    spin0 = p.x_qd + p.spin0
    gear_update(p, d, d.x[spin0:spin0 + 4], p.h)
    if p.act_on:
        actuators_reset(d)
    for i in range(3):
        d.inputs_eval[i] = d.command[i]
    d.inputs_dirty = False
    d.step_count = 0
    start(P, D, table)
    update_outputs(p, d, 0.0)


@jit
def check_state(p, d, x):
    """OK or the code of the first violated limit (value in d.diverged_value)."""
    nq = p.nq
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return NON_FINITE
    vmax = max(abs(x[p.x_v]), abs(x[p.x_v + 1]), abs(x[p.x_v + 2]))
    d.diverged_value = vmax
    if vmax > 150.0:
        return CHASSIS_SPEED
    wmax = max(abs(x[p.x_w]), abs(x[p.x_w + 1]), abs(x[p.x_w + 2]))
    d.diverged_value = wmax
    if wmax > 50.0:
        return CHASSIS_RATE
    for i in range(nq):
        d.diverged_value = abs(x[p.x_qd + i])
        if abs(x[p.x_qd + i]) > 2000.0:
            return RELATIVE_RATE
    for k in range(4):
        if d.out_of_range[k]:                 # extrapolated: how far outside the fit range?
            for kk in range(4):
                for j in range(2):
                    v = x[p.x_q + p.var[kk, j]] if (p.var_used[kk, j] and p.var[kk, j] < nq) else 0.0
                    span = p.sur_hi[kk, j] - p.sur_lo[kk, j]
                    # beyond a quarter span the linear extension of the kinematics (rotation
                    # included) is no longer a linkage: stop with ModelDiverged
                    if v < p.sur_lo[kk, j] - FAR_FRACTION * span or v > p.sur_hi[kk, j] + FAR_FRACTION * span:
                        d.diverged_value = v
                        d.diverged_corner = kk * 2 + j
                        return FAR_OUT_OF_RANGE
            return OK
    return OK


@jit
def update_outputs(p, d, time):
    """ModelOutputs (the out_* fields) from the state and the last evaluation."""
    x = d.x
    iv = p.x_v
    iw = p.x_w
    iqd = p.x_qd
    A = d.A
    quat_matrix(x, p.x_p, A, False)
    d.out_time = time
    for i in range(3):
        d.out_position[i] = x[i]
    d.out_position[2] -= d.origin_height
    d.out_orientation[0] = x[p.x_p + 1]         # x y z w
    d.out_orientation[1] = x[p.x_p + 2]
    d.out_orientation[2] = x[p.x_p + 3]
    d.out_orientation[3] = x[p.x_p]
    d.out_rpy[0] = math.atan2(A[2, 1], A[2, 2])
    d.out_rpy[1] = -math.asin(max(-1.0, min(1.0, A[2, 0])))
    d.out_rpy[2] = math.atan2(A[1, 0], A[0, 0])
    acc, r = d.acc, p.imu_offset
    w0 = x[iw]
    w1 = x[iw + 1]
    w2 = x[iw + 2]
    # IMU: a + alpha x r + w x (w x r), minus gravity (in chassis axes)
    e0 = w1 * r[2] - w2 * r[1]
    e1 = w2 * r[0] - w0 * r[2]
    e2 = w0 * r[1] - w1 * r[0]
    d.out_imu_specific_force[0] = acc[0] + (acc[4] * r[2] - acc[5] * r[1]) + (w1 * e2 - w2 * e1) + GRAVITY * A[2, 0]
    d.out_imu_specific_force[1] = acc[1] + (acc[5] * r[0] - acc[3] * r[2]) + (w2 * e0 - w0 * e2) + GRAVITY * A[2, 1]
    d.out_imu_specific_force[2] = acc[2] + (acc[3] * r[1] - acc[4] * r[0]) + (w0 * e1 - w1 * e0) + GRAVITY * A[2, 2]
    for i in range(3):
        d.out_velocity[i] = x[iv + i]
        d.out_angular_velocity[i] = x[iw + i]
        d.out_acceleration[i] = acc[i]
        d.out_angular_acceleration[i] = acc[3 + i]
        d.out_imu_angular_velocity[i] = x[iw + i]
    d.out_speed = math.sqrt(x[iv] * x[iv] + x[iv + 1] * x[iv + 1] + x[iv + 2] * x[iv + 2])
    for k in range(4):
        d.out_wheel_spin_angle[k] = x[p.x_q + p.spin0 + k]
        d.out_wheel_spin_rate[k] = x[iqd + p.spin0 + k]
        d.out_wheel_drive_torque[k] = d.drive[k]
        d.out_wheel_brake_torque[k] = d.brake_torque[k]
        d.out_steer_angle[k] = d.steer[k]
        d.out_suspension_travel[k] = d.travel[k]
        d.out_tire_normal_load[k] = d.fz[k]
        d.out_tire_slip_ratio[k] = d.slip_ratio[k]
        d.out_tire_slip_angle[k] = d.slip_angle[k]
        d.out_tire_fx[k] = d.fx[k]
        d.out_tire_fy[k] = d.fy[k]
        d.out_tire_mz[k] = d.mz[k]
    d.out_pinion_angle = x[p.x_q + p.pinion]
    d.out_applied_steering_wheel_angle = d.inputs_eval[0]
    d.out_applied_throttle = d.inputs_eval[1]
    d.out_applied_brake = d.inputs_eval[2]


@jit
def _put(rows, row, at, v):
    for i in range(v.size):
        rows[row, at + i] = v[i]
    return at + v.size


@jit
def record_outputs(d, row):
    """The out_* fields as row ``row`` of d.block_out, in OUTPUT_FIELDS order (outputs.
    OUTPUT_COLUMNS): what the caller of a block reads for every step of it. Kernels of their
    own, not inlined: compiled once (cold start), called once per step of a block."""
    o = d.block_out
    o[row, 0] = d.out_time
    o[row, 1] = d.out_speed
    o[row, 2] = d.out_pinion_angle
    o[row, 3] = d.out_applied_steering_wheel_angle
    o[row, 4] = d.out_applied_throttle
    o[row, 5] = d.out_applied_brake
    at = _put(o, row, 6, d.out_position)
    at = _put(o, row, at, d.out_orientation)
    at = _put(o, row, at, d.out_rpy)
    at = _put(o, row, at, d.out_velocity)
    at = _put(o, row, at, d.out_angular_velocity)
    at = _put(o, row, at, d.out_acceleration)
    at = _put(o, row, at, d.out_angular_acceleration)
    at = _put(o, row, at, d.out_imu_specific_force)
    at = _put(o, row, at, d.out_imu_angular_velocity)
    at = _put(o, row, at, d.out_wheel_spin_angle)
    at = _put(o, row, at, d.out_wheel_spin_rate)
    at = _put(o, row, at, d.out_wheel_drive_torque)
    at = _put(o, row, at, d.out_wheel_brake_torque)
    at = _put(o, row, at, d.out_steer_angle)
    at = _put(o, row, at, d.out_suspension_travel)
    at = _put(o, row, at, d.out_tire_normal_load)
    at = _put(o, row, at, d.out_tire_slip_ratio)
    at = _put(o, row, at, d.out_tire_slip_angle)
    at = _put(o, row, at, d.out_tire_fx)
    at = _put(o, row, at, d.out_tire_fy)
    _put(o, row, at, d.out_tire_mz)


@jit_inline
def model_step(P, D, table):
    """Advance D.x by one step (D.step_count + 1); returns OK, or a check code with D.x
    restored."""
    p = P[0]
    d = D[0]
    gear = d.gear
    spin0 = p.x_qd + p.spin0
    gear_update(p, d, d.x[spin0:spin0 + 4], p.h)
    if p.act_on:                              # commands -> actuator positions (actuators.py)
        actuate(p, d)
    if d.inputs_dirty or d.gear != gear:
        # inputs or the gear changed: f(x_n) must see what is in force during this step
        for i in range(3):
            d.inputs_eval[i] = d.command[i]
        d.inputs_dirty = False
        derivative(P, D, table, d.x, d.hist[0])
    for i in range(d.x.size):
        d.backup[i] = d.x[i]
    integrate(P, D, table)
    code = check_state(p, d, d.x)
    if code != OK:
        for i in range(d.x.size):
            d.x[i] = d.backup[i]
        return code
    d.step_count += 1
    update_outputs(p, d, d.step_count * p.h)     # exact: the time is never accumulated
    return OK


def clamp_inputs(lock, old, steering_wheel_angle, throttle, brake):
    """The driver inputs as they come into force: the steering wheel angle within +-lock,
    throttle and brake within 0..1, a non-finite value keeps the one in force (``old``).
    One definition for VehicleModel.set_inputs (Python) and MODE_BLOCK (compiled): written
    out as Python's max(lo, v) / min(hi, v) pick (the same value on ties such as -0.0)."""
    sw, th, br = steering_wheel_angle, throttle, brake
    if math.isfinite(sw):
        sw = sw if sw > -lock else -lock
        sw = sw if sw < lock else lock
    else:
        sw = old[0]
    if math.isfinite(th):
        th = th if th > 0.0 else 0.0
        th = th if th < 1.0 else 1.0
    else:
        th = old[1]
    if math.isfinite(br):
        br = br if br > 0.0 else 0.0
        br = br if br < 1.0 else 1.0
    else:
        br = old[2]
    return sw, th, br


_clamp_inputs = jit_inline(clamp_inputs)


@jit_inline
def block_inputs(p, d, row):
    """VehicleModel.set_inputs(*d.block_inputs[row]) with a steering wheel rate of 0."""
    c = d.command
    u = d.block_inputs
    sw, th, br = _clamp_inputs(p.steering_lock, c, u[row, 0], u[row, 1], u[row, 2])
    if sw != c[0] or th != c[1] or br != c[2] or d.steering_wheel_rate != 0.0:
        d.steering_wheel_rate = 0.0
        c[0] = sw
        c[1] = th
        c[2] = br
        if not p.act_on:                      # else the step's actuators move the inputs
            d.inputs[0] = sw
            d.inputs[1] = th
            d.inputs[2] = br
        d.inputs_dirty = True


@jit
def model_call(P, D, table, mode):
    """The model's one compiled entry point from Python: MODE_STEP -> model_step (returns
    its code), MODE_BLOCK -> D.block_n steps, each after the inputs of its row of
    D.block_inputs (with D.driver_kind set: the driver's commands, written into that row
    first), its outputs then in that row of D.block_out (stops at the first failed
    step: its code, D.block_done steps run),
    MODE_RESET -> reset_step, MODE_DERIVATIVE -> D.f_query = f(D.x_query).
    numba optimises a compiled entry point together with everything it calls: one entry
    point compiles the derivative once instead of once per entry (cold start), and one
    loop serves MODE_STEP and MODE_BLOCK so the step is inlined once; four arguments
    because the call's type dispatch from Python costs per argument."""
    d = D[0]
    if mode == MODE_STEP or mode == MODE_BLOCK:
        block = mode == MODE_BLOCK
        n = d.block_n if block else 1
        d.block_done = 0
        d.block_gear = d.gear
        for k in range(n):
            if block:
                if d.driver_kind != DRIVER_NONE:      # a scenario's driver: its commands
                    driver_stage(P[0], d, k)
                block_inputs(P[0], d, k)
            code = model_step(P, D, table)
            if code != OK:
                return code
            if block:
                record_outputs(d, k)
            d.block_done = k + 1
            d.block_gear = d.gear
        return OK
    if mode == MODE_RESET:
        reset_step(P, D, table)
    else:
        derivative(P, D, table, d.x_query, d.f_query)
    return OK
