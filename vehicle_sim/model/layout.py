"""The one layout table of the compiled model: VehicleParams and VehicleData.

After MuJoCo's mjModel / mjData: ``VehicleParams`` holds everything constant (built once
from the YAML: geometry, surrogate coefficients, force-element tables, tire, powertrain),
``VehicleData`` everything that changes (state, inputs, every intermediate of the
derivative, the integrator's history, the outputs), preallocated. Both are numpy
structured arrays of one record, generated from the tables below: the compiled stages
receive them as two arguments and read fields by name (``d.T[b, i, n]``, ``p.tire_kz[k]``);
Python reads the same memory through ``views(array)`` (``data.T`` is an ndarray view).
A field's shape may name a size (``nq``, ``npow`` ...) resolved per vehicle; a change of
the table or of a size gives another record type, so numba's cache can never hand a
kernel compiled for another layout.

Units SI; bodies ordered carriers FL FR RL RR (0-3), wheels FL FR RL RR (4-7), rack (8),
pinion (9); corners FL FR RL RR; vectors in chassis (base_link) axes unless "world".
"""

from __future__ import annotations

import numpy as np
from numba.core import config as numba_config

from .actuators import N_DELAY
from .drivers import N_DRIVER_PARAMS, N_DRIVER_STATE
from .outputs import OUTPUT_FIELDS, OUTPUT_SIZE

N_BODIES = 10
N_CHANNELS = 21          # surrogate channels (docs/ARCHITECTURE.md)
SUR_NPOW = 9             # surrogate powers per corner variable (degree 8): a compile-time loop length
N_RAYS = 29              # contact rays per wheel on a non-flat road
BLOCK_CAPACITY = 256     # steps per MODE_BLOCK call (~2.5 ms of compiled work per call)

F8, I8, B1 = "f8", "i8", "i1"       # flags as int8 (numba has no nested bool arrays)

# (name, shape, meaning[, dtype]) -- shapes: ints or size names of VehicleParams.sizes
PARAMS = (
    # layout of the state and the relative coordinates
    ("nq", (), "relative coordinates (11)", I8),
    ("nx", (), "state size: r 3, p 4, q nq, v 3, w 3, qd nq, tire 8", I8),
    ("x_p", (), "state index of the chassis quaternion (w, x, y, z), after the position r (0)", I8),
    ("x_q", (), "state index of the relative coordinates q", I8),
    ("x_v", (), "state index of the chassis velocity (chassis axes)", I8),
    ("x_w", (), "state index of the chassis angular velocity", I8),
    ("x_qd", (), "state index of q'", I8),
    ("x_tire", (), "state index of the tire transient deflections (4 x 2)", I8),
    ("spin0", (), "index in q of the first spin coordinate", I8),
    ("pinion", (), "index in q of the pinion angle", I8),
    ("dummy", (), "index nq: the always-zero column that unused corner variables map to", I8),
    ("steered", (), "1 if the front axle steers (2 tie-rod constraints)", I8),
    ("var", (4, 2), "corner variable (x0, x1) -> index in q (dummy if unused)", I8),
    ("cols", (N_BODIES, 3), "each body's nonzero Jacobian columns (ascending), -1 padded", I8),
    ("lc_row", ("nq", "nq"), "columns k < i of the nonzeros of row i of M_p's Cholesky factor (ascending)", I8),
    ("lc_nrow", ("nq",), "their number per row", I8),
    ("lc_col", ("nq", "nq"), "rows i > j of the nonzeros of column j of the factor (ascending)", I8),
    ("lc_ncol", ("nq",), "their number per column", I8),
    ("h", (), "integration step, s"),
    # inertia
    ("cg", (3,), "chassis CG in the design frame, m"),
    ("m_chassis", (), "sprung mass, kg"),
    ("J_chassis", (3, 3), "chassis inertia about its CG, kg m^2"),
    ("m_body", (N_BODIES,), "body masses (carriers: unsprung mass; wheels 0: in the carrier; rack)"),
    ("J_carrier_local", (4, 3, 3), "carrier inertia in its own axes, kg m^2"),
    ("spin_inertia", (4,), "wheel spin inertia, kg m^2"),
    ("J_pinion", (3, 3), "pinion inertia along the column axis, chassis axes, kg m^2"),
    ("pinion_axis", (3,), "unit steering-column axis"),
    ("rack_center", (3,), "rack centre relative to the CG, m"),
    ("rack_gain", (), "rack travel per pinion radian (signed: + steers left), m/rad"),
    ("imu_offset", (3,), "IMU position relative to the CG, m"),
    # suspension super-elements (surrogate) and chassis-fixed points
    ("sur_mono", (4, "npow", "nmono"), "monomial coefficients [corner, x1 power, x0 power * 21 + channel]"),
    ("sur_mid", (4, 2), "centre of the fit range of (x0, x1)"),
    ("sur_scale", (4, 2), "2 / fit range (0 where x1 is unused)"),
    ("sur_clip_lo", (4, 2), "evaluation clamp, low"),
    ("sur_clip_hi", (4, 2), "evaluation clamp, high"),
    ("sur_lo", (4, 2), "fit range, low (divergence check)"),
    ("sur_hi", (4, 2), "fit range, high"),
    ("var_used", (4, 2), "corner variable in use", B1),
    ("spring_upper", (4, 3), "spring seat on the chassis, m"),
    ("damper_upper", (4, 3), "damper mount on the chassis, m"),
    ("tie_rod_inner", (2, 3), "inner tie-rod joints at zero rack travel, m"),
    ("damper_design_length", (4,), "damper length at design position, m"),
    ("tie_rod_length", (2,), "tie-rod length, m"),
    ("travel_design", (4,), "wheel-centre height at design position, m"),
    ("baumgarte", (2,), "tie-rod constraint stabilisation (alpha, beta), 1/s"),
    # tire (Gim), per corner; derived constants of tire.gim.GimTire
    ("tire_R0", (4,), "unloaded radius, m"),
    ("tire_half_R0", (4,), "R0 / 2"),
    ("tire_two_R0", (4,), "2 R0"),
    ("tire_kz", (4,), "vertical stiffness, N/m"),
    ("tire_cz", (4,), "vertical damping, N s/m"),
    ("tire_dmu", (4,), "mu0 - mu1"),
    ("tire_mu0", (4,), "static friction"),
    ("tire_kx", (4,), "carcass stiffness x, N/m"),
    ("tire_ky", (4,), "carcass stiffness y, N/m"),
    ("tire_cx", (4,), "carcass damping x, N s/m"),
    ("tire_cy", (4,), "carcass damping y, N s/m"),
    ("tire_Ks0", (4,), "longitudinal slip stiffness at the nominal load, N"),
    ("tire_Ka0", (4,), "cornering stiffness at the nominal load, N/rad"),
    ("tire_fz0", (4,), "nominal load of the load dependence (0: constant stiffnesses), N"),
    ("tire_ks_var", (4,), "slip stiffness load variation (MF PKX2/PKX1), -"),
    ("tire_ks_exp", (4,), "slip stiffness load exponent (MF PKX3), -"),
    ("tire_ka_peak", (4,), "load of peak cornering stiffness / nominal load (MF PKY2), -"),
    ("tire_ka_norm", (4,), "1 / sin(2 atan(1 / tire_ka_peak))"),
    ("tire_inv_tb", (4,), "1 / sliding relaxation time, 1/s"),
    ("tire_inv_tq", (4,), "1 / sliding limit time, 1/s"),
    ("tire_steady", (), "1: the paper's steady-slip tire (no carcass states)", I8),
    ("tire_neg_crr", (4,), "- rolling resistance coefficient"),
    ("tire_Kg", (4,), "camber stiffness, N/rad"),
    # springs, dampers, stops, bars
    ("spring_rate", (4,), "coil spring rate, N/m"),
    ("spring_free_length", (4,), "coil spring free length, m"),
    ("bump_clearance", (4,), "bump-stop clearance (damper compression), m"),
    ("bump_rate", (4,), "bump-stop rate, N/m"),
    ("bump_cubic", (4,), "bump-stop cubic rate, N/m^3"),
    ("rebound_clearance", (4,), "rebound-stop clearance, m"),
    ("rebound_rate", (4,), "rebound-stop rate, N/m"),
    ("rebound_cubic", (4,), "rebound-stop cubic rate, N/m^3"),
    ("damper_bump_x", (4, "ntab"), "bump table speeds (padded), m/s"),
    ("damper_bump_y", (4, "ntab"), "bump table forces, N"),
    ("damper_bump_n", (4,), "bump table lengths", I8),
    ("damper_bump_slope", (4,), "bump table slope beyond its end, N s/m"),
    ("damper_rebound_x", (4, "ntab"), "rebound table speeds (padded), m/s"),
    ("damper_rebound_y", (4, "ntab"), "rebound table forces, N"),
    ("damper_rebound_n", (4,), "rebound table lengths", I8),
    ("damper_rebound_slope", (4,), "rebound table slope beyond its end, N s/m"),
    ("antiroll_rate", (2,), "anti-roll bar rate per axle on travel difference, N/m"),
    # brakes, steering column
    ("brake_max", (4,), "brake torque capacity at full pedal, N m"),
    ("brake_stick_time", (), "time in which a braked wheel is brought to rest, s"),
    ("drive_reaction_on_chassis", (4,), "1: inboard differential, the drive-shaft reaction acts on the chassis"),
    ("defects", (), "test-only: reinstated defects (model/defects.py bit mask), 0 in use", I8),
    ("column_k", (), "steering column torsion stiffness, N m/rad"),
    ("column_c", (), "steering column damping, N m s/rad"),
    ("steering_lock", (), "steering wheel lock, rad"),
    ("rack_stop_k", (), "rack end stop stiffness at the lock, pinion-referred, N m/rad"),
    ("rack_stop_c", (), "rack end stop damping while pressed, N m s/rad"),
    # actuator dynamics, opt-in (actuators.py): steering wheel, throttle, brake
    ("act_on", (), "actuator dynamics on (0: the commands are in force at once)", B1),
    ("act_delay", (3,), "dead time per channel, steps", I8),
    ("act_tau", (3,), "first-order lag time constant per channel, s (0: none)"),
    ("act_rate", (3,), "rate limit per channel, rad/s or 1/s (inf: none)"),
    # powertrain
    ("pt_speed_weights", (4,), "wheel-speed weights of the turbine speed"),
    ("pt_split", (4,), "drive torque split per wheel"),
    ("pt_gear_ratios", ("ngear",), "gear ratios"),
    ("pt_final_drive", (), "final drive ratio"),
    ("pt_idle_speed", (), "idle speed, rpm"),
    ("pt_stall_speed", (), "converter stall speed, rpm"),
    ("pt_stall_torque_ratio", (), "converter stall torque ratio"),
    ("pt_drag_torque", (), "engine drag torque, N m"),
    ("pt_efficiency", (), "driveline efficiency"),
    ("pt_map_speed", ("nmap",), "engine map speeds, rpm"),
    ("pt_map_torque", ("nmap",), "full-throttle torque, N m"),
    ("pt_shift_up_speed", (), "up-shift schedule speed, rpm"),
    ("pt_shift_down_speed", (), "down-shift schedule speed, rpm"),
    ("pt_min_shift_interval", (), "minimum time between shifts, s"),
    # road (circular bump; a profile's table is the separate ``road_table`` array)
    ("road_kind", (), "0 flat, 1 circular bump, 2 profile h(x), 3 profile h(x, y)", I8),
    ("bump_center_x", (), "bump centre, m"),
    ("bump_width", (), "bump chord, m"),
    ("bump_zc", (), "arc centre height (<= 0), m"),
    ("bump_rc2", (), "arc radius squared, m^2"),
    ("profile_nx", (), "profile x points", I8),
    ("profile_ny", (), "profile y points (0: h(x))", I8),
    ("ray_cos", (N_RAYS,), "cos of the contact ray angles (+-70 deg)"),
    ("ray_sin", (N_RAYS,), "sin of the contact ray angles"),
    # integrator
    ("method", (), "0 Adams-Bashforth (order 1 = Euler), 1 RK4, 2 AM-PECE", I8),
    ("order", (), "Adams-Bashforth order / history length", I8),
    ("ab_coef", (3, 3), "h x AB coefficients of order 1..3 (row order - 1), newest first"),
    ("ab3", (3,), "AB3 coefficients (AM-PECE predictor), newest first"),
    ("am3", (4,), "3-step Adams-Moulton coefficients (f_n+1 first)"),
)

DATA = (
    # state, inputs, evaluation bookkeeping
    ("x", ("nx",), "state x_n"),
    ("inputs", (3,), "steering wheel angle (rad), throttle, brake in force for f"),
    ("steering_wheel_rate", (), "steering wheel angular rate in force for f (column damper), rad/s"),
    ("command", (3,), "driver commands as set (= inputs unless act_on; logged as applied)"),
    ("act_line", (3, N_DELAY), "dead-time delay lines of the commands (ring buffers)"),
    ("act_head", (), "delay-line index of the newest command", I8),
    ("gear", (), "engaged gear index for f", I8),
    ("since_shift", (), "time since the last shift, s"),
    ("gear_fresh", (), "the next gear update picks the gear for the current speed", B1),
    ("inputs_dirty", (), "inputs changed since f(x_n) was evaluated", B1),
    ("inputs_eval", (3,), "commands f(x_n) was evaluated with (logged as applied)"),
    ("origin_height", (), "initial base_link height (odom z = 0 there), m"),
    ("diverged_value", (), "the offending value of the last failed state check"),
    ("diverged_corner", (), "corner * 2 + variable of a FAR_OUT_OF_RANGE stop", I8),
    ("x_eval", ("nx",), "state of the last full evaluation (stage skip)"),
    ("step_count", (), "steps since the reset (the step ends at (step_count + 1) h)", I8),
    ("x_query", ("nx",), "state of a derivative asked for from Python (MODE_DERIVATIVE)"),
    ("f_query", ("nx",), "its derivative"),
    ("x_eval_valid", (), "x_eval holds a state", B1),
    # a block of steps in one call (MODE_BLOCK, stepper.model_call)
    ("block_n", (), "steps of the block to run (rows of block_inputs)", I8),
    ("block_inputs", (BLOCK_CAPACITY, 3), "per-step driver inputs of the block (as set_inputs)"),
    ("block_out", (BLOCK_CAPACITY, OUTPUT_SIZE), "the out_* fields after each step run (OUTPUT_COLUMNS)"),
    ("block_done", (), "steps of the block run (all, or those before the failed one)", I8),
    ("block_gear", (), "engaged gear after the last step run", I8),
    ("driver_kind", (), "the block's driver (drivers.DRIVER_*); DRIVER_NONE: the rows of block_inputs", I8),
    ("driver_params", (N_DRIVER_PARAMS,), "its numbers (drivers.DRIVER_PARAMS order)"),
    ("driver_state", (N_DRIVER_STATE,), "its state: PI integral, launch phase"),
    # corner kinematics (super-element surrogates)
    ("A", (3, 3), "chassis -> world rotation"),
    ("qx", ("nq1",), "q with the dummy (zero) coordinate appended"),
    ("qdx", ("nq1",), "q' with the dummy coordinate appended"),
    ("X", (4, 2), "corner variables"),
    ("Xd", (4, 2), "corner variable rates"),
    ("XdXd", (4, 2, 2), "products of the corner variable rates"),
    ("sur_val", (4, N_CHANNELS), "surrogate channels (wheel centre, rotation, spring, damper, tie rod)"),
    ("sur_d1", (4, N_CHANNELS, 2), "first derivatives of the channels"),
    ("sur_d2", (4, N_CHANNELS, 2, 2), "second derivatives"),
    ("out_of_range", (4,), "corner variables outside the fit range (extrapolated)", B1),
    ("sur_beyond", (4, 2), "distance of each corner variable beyond its fit range (0 inside), m or rad"),
    ("rho_c", (4, 3), "carrier CG (wheel centre) relative to the chassis CG, m"),
    ("spin_axis", (4, 3), "wheel spin axes"),
    ("heading", (4, 3), "wheel headings"),
    ("H", (4, 2, 3), "carrier angular-velocity Jacobian columns per corner variable"),
    ("acc_pos", (4, 3), "(d/dt T) q' of the carriers"),
    ("acc_rot", (4, 3), "(d/dt R) q' of the carriers"),
    ("Mt", (3, 3), "scratch 3x3"),
    ("Cdd", (3, 3), "carrier rotation's second time derivative along the corner velocities"),
    ("CJ", (3, 3), "carrier rotation times its local inertia"),
    # velocity transformation (eq. 3-5)
    ("T", (N_BODIES, 3, "nq1"), "translational Jacobians w.r.t. q (dummy column last)"),
    ("R", (N_BODIES, 3, "nq1"), "rotational Jacobians w.r.t. q"),
    ("rho", (N_BODIES, 3), "body reference points relative to the chassis CG, m"),
    ("J", (N_BODIES, 3, 3), "body inertias, chassis axes"),
    ("vel_b", (N_BODIES, 3), "absolute body velocities"),
    ("omega_b", (N_BODIES, 3), "absolute body angular velocities"),
    ("Rqd", (N_BODIES, 3), "relative body angular velocities R q'"),
    ("D_t", (N_BODIES, 3), "quadratic-velocity terms, translation (eq. 5)"),
    ("D_r", (N_BODIES, 3), "quadratic-velocity terms, rotation"),
    ("F", (N_BODIES, 3), "applied forces on the bodies"),
    ("N", (N_BODIES, 3), "applied torques about the body reference points"),
    ("wc_world", (4, 3), "wheel centres, world, m"),
    ("spin_axis_world", (4, 3), "spin axes, world"),
    # road contact (world)
    ("contact_point", (4, 3), "contact points, world, m"),
    ("normal", (4, 3), "road normals at the contact"),
    ("deflection", (4,), "radial tire compression (<= 0 airborne), m"),
    ("forward", (4, 3), "contact frame x (wheel heading in the road plane)"),
    ("lateral", (4, 3), "contact frame y"),
    ("inclination", (4,), "camber angle, + top leaning left, rad"),
    # tire (Gim)
    ("v_wc", (4, 3), "wheel-centre velocities, world"),
    ("arm", (4, 3), "contact point - wheel centre, world"),
    ("v_x", (4,), "wheel-centre speed along the heading, m/s"),
    ("v_y", (4,), "contact-centre lateral speed, m/s"),
    ("deflection_rate", (4,), "deflection rate, m/s"),
    ("fz", (4,), "tire normal loads, N"),
    ("fx", (4,), "tire longitudinal forces, N"),
    ("fy", (4,), "tire lateral forces, N"),
    ("mz", (4,), "aligning moments, N m"),
    ("my", (4,), "rolling-resistance moments, N m"),
    ("rolling_radius", (4,), "effective rolling radius, m"),
    ("loaded_radius", (4,), "loaded radius, m"),
    ("contact_length", (4,), "contact length, m"),
    ("slip_ratio", (4,), "slip ratio"),
    ("slip_angle", (4,), "slip angle, rad"),
    ("friction", (4,), "friction coefficient"),
    ("tire_state_rate", (4, 2), "transient deflection rates, m/s"),
    ("spin_abs", (4,), "wheel absolute angular velocity about its spin axis, rad/s"),
    ("tire_spin_torque", (4,), "tire torque about the spin axis, N m"),
    # suspension force elements
    ("spring_length", (4,), "coil spring length, m"),
    ("spring_force", (4,), "coil spring force (+ pushes apart), N"),
    ("damper_force", (4,), "damper + stops force, N"),
    ("travel", (4,), "wheel-centre vertical travel, + bump, m"),
    ("bar_force", (4,), "anti-roll bar force on each wheel, N"),
    ("gen_force", (4, 2), "generalised force per corner variable"),
    ("Q_state", ("nq1",), "generalised forces of the state-only elements"),
    ("Q", ("nq1",), "generalised forces on q"),
    # driveline, brakes
    ("drive", (4,), "drive torques, N m"),
    ("brake_cap", (4,), "brake torque capacity, N m"),
    ("brake_torque", (4,), "applied brake torques, N m"),
    ("engine_speed", (), "engine speed, rpm"),
    ("torque_ratio", (), "converter torque ratio"),
    ("engine_updated", (), "engine_speed/torque_ratio were set by the last evaluation", B1),
    ("steer", (4,), "road-wheel steer angles, rad"),
    # tie-rod constraints (eq. 6-8)
    ("G", (2, "nq1"), "constraint Jacobian dPhi/dq"),
    ("gamma", (2,), "constraint right-hand side (Baumgarte stabilised)"),
    # assembly (eq. 6 -> 7)
    ("Mg", (6, 6), "chassis block of the mass matrix"),
    ("Fg", (6,), "chassis right-hand side"),
    ("Pg", ("nq", 6), "coupling block"),
    ("Mp", ("nq", "nq"), "relative-coordinate mass matrix"),
    ("JR", (N_BODIES, 3, 3), "J R over each body's nonzero columns"),
    ("f_b", (N_BODIES, 3), "body forces less inertia of the D terms"),
    ("n_b", (N_BODIES, 3), "body torques less inertia and gyroscopic terms"),
    ("tau_T", ("nq",), "T^T f_b"),
    ("tau_R", ("nq",), "R^T n_b"),
    ("tau", ("nq",), "right-hand side on q"),
    # reduced solve (eq. 8-9)
    ("Lc", ("nq", "nq"), "Cholesky factor of M_p"),
    ("mp_ok", (), "M_p and the reduced 6x6 matrix positive definite", B1),
    ("Z", ("nq", 8), "M_p^-1 [G^T | P_g]"),
    ("W_inv", (4,), "(G M_p^-1 G^T)^-1, row-major 2x2"),
    ("c_term", ("nq",), "M_p^-1 G^T W^-1 gamma"),
    ("NPg", ("nq", 6), "N P_g"),
    ("Ms0", (6, 6), "M_g - P_g^T N P_g"),
    ("Ls", (6, 6), "Cholesky factor of M_g - P_g^T N P_g (lower)"),
    ("rhs", (6,), "6x6 right-hand side"),
    ("zt", ("nq", 1), "M_p^-1 tau"),
    ("Ntau", ("nq",), "N tau"),
    ("rr", ("nq", 1), "tau - P_g Y1, then M_p^-1 of it"),
    ("acc", (6,), "chassis acceleration Y1 = [a, alpha], chassis axes"),
    ("qdd", ("nq",), "relative accelerations"),
    ("tmp", (2, 3), "scratch vectors"),
    # integrator
    ("hist", (3, "nx"), "derivative history, hist[0] = f(x_n)"),
    ("hist_count", (), "valid history entries", I8),
    ("k", (4, "nx"), "RK4 stages"),
    ("xs", ("nx",), "intermediate state"),
    ("x0", ("nx",), "state at the step start (AM-PECE)"),
    ("fp", ("nx",), "f at the predictor (AM-PECE)"),
    ("backup", ("nx",), "state before the step (restored on divergence)"),
) + tuple(("out_" + name, shape, meaning) for name, shape, meaning in OUTPUT_FIELDS)


def _shape(shape, sizes):
    return tuple(int(sizes[s]) if isinstance(s, str) else int(s) for s in shape)


_DTYPES: dict = {}


def make_dtype(table, sizes) -> np.dtype:
    """The record type of ``table`` with the named sizes resolved. One dtype OBJECT per
    layout: numba's dispatcher finds the compiled kernel for an argument's dtype by
    identity first; an equal but distinct dtype of ~200 fields costs a full comparison
    (~15 us) on every call."""
    key = (tuple(row[0] for row in table), tuple(sorted((k, int(v)) for k, v in sizes.items())))
    dt = _DTYPES.get(key)
    if dt is None:
        dt = _DTYPES[key] = np.dtype([(name, (rest[1] if len(rest) > 1 else F8), _shape(shape, sizes))
                                      for name, shape, *rest in table], align=True)
    return dt


class Views:
    """Named numpy views of one record (``views.T`` is the array, in place)."""

    def __init__(self, record_array):
        object.__setattr__(self, "_array", record_array)
        for name in record_array.dtype.names:
            field = record_array[name]                  # (1, *shape) view
            object.__setattr__(self, name, field[0] if field.ndim > 1 else field.reshape(()))

    def __setattr__(self, name, value):
        getattr(self, name)[...] = value

    @property
    def array(self):
        return self._array


def allocate(table, sizes):
    """(record array of one zeroed record, its Views)."""
    arr = np.zeros(1, dtype=make_dtype(table, sizes))
    if numba_config.DISABLE_JIT:
        arr = arr.view(_UncompiledRecords)
    return arr, Views(arr)


class _UncompiledRecords(np.ndarray):
    """The record array under NUMBA_DISABLE_JIT=1, where the stages run as Python: its
    record (``d = D[0]``) reads and writes fields as attributes, as compiled code does.
    (np.recarray's records would not do: numpy's own attributes shadow fields such as
    ``T`` and ``var``.)"""

    def __getitem__(self, index):
        item = super().__getitem__(index)
        return _RecordFields(item) if isinstance(item, np.void) else item


class _RecordFields:
    __slots__ = ("_record",)

    def __init__(self, record):
        object.__setattr__(self, "_record", record)

    def __getattr__(self, name):
        return self._record[name]          # an array field: a view of the record's memory

    def __setattr__(self, name, value):
        self._record[name] = value


def fields(table, names):
    """The rows of ``table`` named ``names``: a subsystem's own small record (the tire,
    a road, ...) with the same fields, so its compiled kernel runs on either record."""
    rows = {row[0]: row for row in table}
    return tuple(rows[n] for n in names)
