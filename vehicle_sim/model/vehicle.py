"""The 15-DOF vehicle in relative coordinates with suspension super-elements.

Formulation after Choi, Lee & Yoo, SAE 953763 (the "paper"):

* Bodies: chassis (1), four wheel carriers, four spinning wheels, steering rack and
  pinion. The carriers' poses come from the suspension super-elements (loop-closure
  kinematics fitted by ``suspension.surrogate``), the wheels spin on the carriers.
* Coordinates: chassis 6 + 11 relative ``q`` (front travel/steer per corner, rear
  axle pair, four spins, pinion) = 17; two tie-rod constraints Phi(q) = 0 => 15 DOF.
* Velocity transformation (eq. 3-5): for every body b,
  ``Y_b = B1_b Y_1 + B2_b q'``, ``Y_b' = B1_b Y_1' + B2_b q'' + D_b`` with
  ``B1 = [[I, -rho~], [0, I]]``, ``B2 = [[T], [R]]`` (T, R: translational and
  rotational Jacobians of the body w.r.t. q) and the quadratic-velocity terms D_b.
* Equations of motion (eq. 6 -> 7): ``M_g Y1' + P_g^T q'' = F_g``,
  ``P_g Y1' + M_p q'' + G^T lambda = tau_g``, ``G q'' = gamma``; reduced as in
  eq. 8-9 so the largest system solved per step is the 6x6
  ``(M_g - P_g^T N P_g) Y1' = F_g - P_g^T (N tau_g + M_p^-1 G^T W^-1 gamma)``
  with ``W = G M_p^-1 G^T`` (2x2, the tie-rod multipliers) and
  ``N = M_p^-1 - M_p^-1 G^T W^-1 G M_p^-1``.

All vectors are expressed in chassis (base_link) axes; ``Y1 = [a1, omega']`` is the
chassis CG's absolute acceleration and angular acceleration. SI units throughout.
Nothing here knows about ROS.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from . import actuators
from .brakes import Brakes
from .defects import defect_mask
from .drivers import DRIVER_NONE
from .config import load_vehicle_config
from .force_elements import AntiRollBar, SuspensionForces
from .integrators import AB_COEFFICIENTS, AM3_COEFFICIENTS, check_method
from .jit import CACHE_DIR, entry_point
from .layout import BLOCK_CAPACITY, DATA, N_BODIES, N_CHANNELS, PARAMS, SUR_NPOW, allocate
from .outputs import OUTPUT_FIELDS, OUTPUT_SIZE, ModelOutputs
from .powertrain import Powertrain
from .road import RAY_ANGLES, road_from_spec, road_params
from .spatial import cross, quat_from_rpy, rpy_from_matrix
from .stages import GRAVITY  # noqa: F401 (re-exported: tests, validation)
from .stages import quat_matrix
from .stepper import (CHASSIS_RATE, CHASSIS_SPEED, FAR_OUT_OF_RANGE, METHOD_AB, METHOD_AM_PECE,
                      METHOD_RK4, MODE_BLOCK, MODE_DERIVATIVE, MODE_RESET, MODE_STEP, NON_FINITE,
                      RELATIVE_RATE, clamp_inputs, model_call)
from .steering import SteeringSystem
from .suspension import make_suspension
from .suspension.surrogate import CornerSurrogates
from .tire.gim import GimTire

# channel layout of the suspension surrogate (docs/ARCHITECTURE.md)
_WC, _ROT, _SPRING, _DAMPER, _TIEROD = slice(0, 3), slice(3, 12), slice(12, 15), slice(15, 18), slice(18, 21)

N_CARRIER, N_WHEEL = 0, 4        # body index offsets: carriers 0-3, wheels 4-7
B_RACK, B_PINION = 8, 9


_SURROGATE_CACHE: dict = {}


def _surrogates(axles, front, rear) -> CornerSurrogates:
    """Fit the suspension surrogates once per distinct pair of axle sections: per process,
    and on disk beside the compiled kernels (jit.CACHE_DIR, renamed by any change of a model
    source), so that a start with a warm cache skips the loop-closure solves (~0.8 s)."""
    key = json.dumps(axles, sort_keys=True, default=str)
    sur = _SURROGATE_CACHE.get(key)
    if sur is None:
        path = Path(CACHE_DIR) / "surrogates" / (hashlib.sha1(key.encode()).hexdigest()[:24] + ".npy")
        stored = _load_array(path)
        sur = _SURROGATE_CACHE[key] = CornerSurrogates(front, rear, coefficients=stored)
        if stored is None or stored.shape != sur.coefficients.shape:
            _store_array(path, sur.coefficients)
    return sur    # shared: evaluate() is re-entrant only in the sense of sequential calls


def _load_array(path):
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        return None


def _store_array(path, array) -> None:
    """Atomically (another process may read or write the same file); an unwritable cache
    only costs the next start the fit."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as f:
            np.save(f, array)
        os.replace(f.name, path)
    except OSError:
        pass


class ModelDiverged(RuntimeError):
    """The integration left the physical range (paper Table 2's "X")."""

    def __init__(self, time: float, reason: str):
        super().__init__(f"model diverged at t = {time:.4f} s: {reason}")
        self.time = time
        self.reason = reason


class _Layout:
    """Index bookkeeping of the state vector and the relative coordinates."""

    def __init__(self, front, rear):
        self.n_front, self.n_rear = front.n_coords, rear.n_coords
        self.spin0 = self.n_front + self.n_rear          # first spin coordinate
        self.pinion = self.spin0 + 4
        self.nq = self.pinion + 1                         # relative coordinates (11)
        self.dummy = self.nq                              # scatter target of unused x1
        # corner local variables (x0, x1) -> index in q (dummy when unused)
        var = np.full((4, 2), self.dummy, dtype=np.intp)
        for axle, offset, susp in ((0, 0, front), (1, self.n_front, rear)):
            for side in (0, 1):
                idx = susp.corner_variables(side)
                for j, i in enumerate(idx):
                    if i is not None:
                        var[2 * axle + side, j] = offset + i
        self.var = var
        self.var_used = var != self.dummy
        nq = self.nq
        # state: r(3) p(4) q(nq) | v(3) w(3) qd(nq) | tire states(8)
        self.r = slice(0, 3)
        self.p = slice(3, 7)
        self.q = slice(7, 7 + nq)
        self.v = slice(7 + nq, 10 + nq)
        self.w = slice(10 + nq, 13 + nq)
        self.qd = slice(13 + nq, 13 + 2 * nq)
        self.tire = slice(13 + 2 * nq, 21 + 2 * nq)
        self.n = 21 + 2 * nq


def factor_pattern(cols, nq):
    """Structural nonzeros of the Cholesky factor of M_p (stages.cholesky): M_p couples the
    Jacobian columns of each body (``cols``, -1 padded), the factor adds its fill-in.
    Returns (row lists, row counts, column lists, column counts), ascending, -1 padded."""
    nz = np.eye(nq, dtype=bool)
    for body in cols:
        used = [int(c) for c in body if c >= 0]
        nz[np.ix_(used, used)] = True
    nz = np.tril(nz)
    for j in range(nq):                   # symbolic elimination: column j fills rows x rows
        rows = np.flatnonzero(nz[j + 1:, j]) + j + 1
        nz[np.ix_(rows, rows)] |= np.tril(np.ones((rows.size, rows.size), dtype=bool))
    row, col = -np.ones((nq, nq), dtype=np.int64), -np.ones((nq, nq), dtype=np.int64)
    nrow, ncol = np.zeros(nq, dtype=np.int64), np.zeros(nq, dtype=np.int64)
    for i in range(nq):
        left = np.flatnonzero(nz[i, :i])
        below = np.flatnonzero(nz[i + 1:, i]) + i + 1
        nrow[i], ncol[i] = left.size, below.size
        row[i, :left.size], col[i, :below.size] = left, below
    return row, nrow, col, ncol


class VehicleModel:
    """The vehicle plant. See docs/ARCHITECTURE.md for the API contract.

    Parameters
    ----------
    config : dict or str
        Validated vehicle config, or a name / path for ``load_vehicle_config``.
    integrator : str
        euler, ab2 (default, the paper's choice), ab3, rk4 or am-pece.
    step : float
        Fixed step, s (default 0.002, the paper's choice).
    road : Road, str, dict or None
        Road object or spec for ``road_from_spec`` (default flat).
    initial_speed : float
        Forward speed at t = 0, m/s.
    initial_pose : (x, y, yaw)
        Initial position (m) and heading (rad) in odom.
    tire_model : "transient" (carcass states, default) or "steady" (the paper's steady-slip
        Gim tire); None: the config's ``tire_model``.
    reinstate_defects : names of model/defects.py, test-only (the validation's mutation test).

    The physics is compiled (numba): ``stages.py`` (the derivative), ``stepper.py`` (the
    whole step) on the VehicleParams / VehicleData records of ``layout.py``; this class
    builds them from the config and is the Python front (inputs, step, outputs, reset).
    """

    def __init__(self, config, integrator: str = "ab2", step: float = 0.002, road=None,
                 initial_speed: float = 0.0, initial_pose=(0.0, 0.0, 0.0), tire_model: str | None = None,
                 reinstate_defects=()):
        if isinstance(config, (str, os.PathLike)):
            config = load_vehicle_config(config)
        self.config = config
        self.step_size = float(step)
        check_method(integrator, self.step_size)
        self.integrator_name = integrator
        if road is None or isinstance(road, (str, dict)):
            road = road_from_spec(road or "flat")
        self._road = road
        if not np.isfinite(initial_speed):
            raise ValueError(f"initial_speed must be finite, got {initial_speed!r}")
        self.initial_speed = float(initial_speed)
        self.initial_pose = tuple(float(v) for v in initial_pose)

        axles = config["axles"]
        self.front = make_suspension(axles["front"])
        self.rear = make_suspension(axles["rear"])
        self.surrogates = _surrogates(axles, self.front, self.rear)
        self.tire = GimTire.from_config(config, tire_model)
        self.tire_model = self.tire.model
        self.defects = defect_mask(reinstate_defects)
        self.suspension_forces = SuspensionForces.from_config(config)
        self.antiroll = AntiRollBar.from_config(config)
        self.powertrain = Powertrain.from_config(config)
        self.brakes = Brakes.from_config(config)
        self.steering = SteeringSystem.from_config(config)
        self.L = _Layout(self.front, self.rear)
        self.n_coordinates = 6 + self.L.nq
        self.n_constraints = 2 if self.front.steered else 0
        self.dof = self.n_coordinates - self.n_constraints
        self._build_constants()
        self._allocate()
        self._inputs_t = (0.0, 0.0, 0.0)      # the inputs in force as Python floats
        self._sw_rate = 0.0
        self._lock = float(self.steering.steering_wheel_lock)
        self._x_static = self._static_equilibrium()
        self.reset()

    # ------------------------------------------------------------------ construction
    def _build_constants(self):
        cfg, L = self.config, self.L
        ch = cfg["chassis"]
        self.cg = np.array(ch["cg"], dtype=float)
        self.m_chassis = float(ch["mass"])
        I = ch["inertia"]
        self.J_chassis = np.array([[I["ixx"], -I.get("ixy", 0.0), -I.get("ixz", 0.0)],
                                   [-I.get("ixy", 0.0), I["iyy"], -I.get("iyz", 0.0)],
                                   [-I.get("ixz", 0.0), -I.get("iyz", 0.0), I["izz"]]], dtype=float)
        self.imu_offset = np.array(cfg.get("imu", {}).get("position", ch["cg"]), dtype=float) - self.cg
        axle_of = ("front", "front", "rear", "rear")
        ax = [cfg["axles"][a] for a in axle_of]
        self.m_unsprung = np.array([a["unsprung"]["mass"] for a in ax], dtype=float)
        self.J_carrier_local = np.zeros((4, 3, 3))
        for k, a in enumerate(ax):
            ui = a["unsprung"]["inertia"]
            self.J_carrier_local[k] = np.diag([ui["ixx"], ui["iyy"], ui["izz"]])
        self.spin_inertia = np.array([a["wheel"]["spin_inertia"] for a in ax], dtype=float)
        st = self.steering
        self.rack_mass = float(st.rack_mass)
        self.pinion_inertia = float(st.pinion_inertia)
        self.m_total = self.m_chassis + self.m_unsprung.sum() + self.rack_mass
        # pinion axis: along the steering column, rearward and up (25 deg), chassis axes
        a = np.array([-np.cos(np.radians(25.0)), 0.0, np.sin(np.radians(25.0))])
        self.pinion_axis = a / np.linalg.norm(a)
        # design-position channels and chassis-fixed points
        X0 = np.zeros((4, 2))
        val, d1, d2 = self._sur_val, self._sur_d1, self._sur_d2 = (
            np.zeros((4, 21)), np.zeros((4, 21, 2)), np.zeros((4, 21, 2, 2)))
        self.surrogates.evaluate(X0, val, d1, d2)
        self.wheel_center_design = val[:, _WC].copy()
        self.spring_upper = np.zeros((4, 3))
        self.damper_upper = np.zeros((4, 3))
        self.tie_rod_inner = np.zeros((2, 3))
        for k, (susp, side) in enumerate(((self.front, 0), (self.front, 1), (self.rear, 0), (self.rear, 1))):
            pts = susp.chassis_points(side)
            self.spring_upper[k] = pts["spring_upper"]
            self.damper_upper[k] = pts["damper_upper"]
            if k < 2 and self.front.steered:
                self.tie_rod_inner[k] = pts["tie_rod_inner"]
        self.damper_design_length = np.linalg.norm(val[:, _DAMPER] - self.damper_upper, axis=1)
        if self.front.steered:
            self.tie_rod_length = np.linalg.norm(val[:2, _TIEROD] - self.tie_rod_inner, axis=1)
            self.rack_center = self.tie_rod_inner.mean(axis=0) - self.cg
        else:
            self.tie_rod_length = np.ones(2)
            self.rack_center = np.zeros(3)
        # rack displacement per pinion radian, signed so that + pinion (+ steering wheel) steers left
        self.rack_gain = float(st.pinion_radius) * self._steer_sign()
        # Baumgarte stabilisation of the tie-rod constraints, 1/s (h*lambda << 1 at 2 ms)
        self.baumgarte_alpha, self.baumgarte_beta = 20.0, 20.0
        # brake stick time constant (a parameter of the brake, not of the integrator)
        self.brake_stick_time = float(cfg["brakes"]["stick_time"])
        # inboard differential: the drive-shaft reaction acts on the chassis
        inboard = cfg["powertrain"]["differential"] == "inboard"
        self.drive_reaction_on_chassis = np.full(4, 1.0 if inboard else 0.0)

    def _steer_sign(self) -> float:
        """+1 if moving the rack to +y steers the front wheels left, else -1."""
        if not self.front.steered:
            return 1.0
        if hasattr(self.front, "steer_for_rack"):
            d = self.front.steer_for_rack(0, 0.0, 1e-3)
            return 1.0 if d > 0.0 else -1.0
        return 1.0

    def _allocate(self):
        """VehicleParams and VehicleData (layout.py) for this vehicle, road and integrator;
        the attributes the rest of the code reads are named views of them."""
        L, sur, t, sf, pt = self.L, self.surrogates, self.tire, self.suspension_forces, self.powertrain
        npow = sur._mono.shape[2]
        if npow != SUR_NPOW:         # the kernels unroll the power loops (layout.SUR_NPOW)
            raise ValueError(f"suspension surrogate with {npow} powers per variable; the model "
                             f"is compiled for {SUR_NPOW} (degree {SUR_NPOW - 1})")
        ntab = sf.table_size
        sizes = {"nq": L.nq, "nq1": L.nq + 1, "nx": L.n, "npow": npow, "nmono": N_CHANNELS * npow,
                 "ntab": ntab, "nmap": pt.speed_map.size, "ngear": pt.gear_ratios.size}
        self._P, p = allocate(PARAMS, sizes)
        self._D, d = allocate(DATA, sizes)
        self._pv, self._dv = p, d
        p.nq, p.nx, p.spin0, p.pinion, p.dummy = L.nq, L.n, L.spin0, L.pinion, L.dummy
        p.x_p, p.x_q, p.x_v, p.x_w, p.x_qd, p.x_tire = (L.p.start, L.q.start, L.v.start, L.w.start,
                                                          L.qd.start, L.tire.start)
        p.steered = 1 if self.n_constraints else 0
        p.var = L.var
        cols = -np.ones((N_BODIES, 3), dtype=np.int64)
        for k in range(4):
            used = sorted(int(i) for i in L.var[k] if i != L.dummy)
            cols[k, :len(used)] = used
            cols[N_WHEEL + k, :len(used) + 1] = used + [L.spin0 + k]
        cols[B_RACK, 0] = cols[B_PINION, 0] = L.pinion
        p.cols = cols
        p.lc_row, p.lc_nrow, p.lc_col, p.lc_ncol = factor_pattern(cols, L.nq)
        p.h = self.step_size
        m_body = np.zeros(N_BODIES)
        m_body[N_CARRIER:N_CARRIER + 4] = self.m_unsprung
        m_body[B_RACK] = self.rack_mass
        for name in ("cg", "m_chassis", "J_chassis", "J_carrier_local", "spin_inertia", "pinion_axis",
                     "rack_center", "rack_gain", "imu_offset", "spring_upper", "damper_upper",
                     "tie_rod_inner", "damper_design_length", "tie_rod_length", "brake_stick_time",
                     "drive_reaction_on_chassis", "defects"):
            setattr(p, name, getattr(self, name))
        p.m_body = m_body
        p.J_pinion = self.pinion_inertia * np.outer(self.pinion_axis, self.pinion_axis)
        p.travel_design = self.wheel_center_design[:, 2]
        p.baumgarte = (self.baumgarte_alpha, self.baumgarte_beta)
        # surrogate monomials re-ordered [corner, x1 power, x0 power, channel] (stages.surrogate_evaluate)
        p.sur_mono = sur._mono.reshape(4, N_CHANNELS, npow, npow).transpose(0, 3, 2, 1).reshape(4, npow, -1)
        p.sur_mid, p.sur_scale, p.sur_clip_lo, p.sur_clip_hi = sur._mid, sur._scale, sur._clip_lo, sur._clip_hi
        p.sur_lo, p.sur_hi, p.var_used = sur.lo, sur.hi, L.var_used
        t.write_params(p)
        sf.write_params(p)
        p.antiroll_rate = self.antiroll.rate
        p.brake_max = self.brakes.max_torque
        st = self.steering
        p.column_k, p.column_c, p.steering_lock = st.column.k, st.column.c, st.steering_wheel_lock
        p.rack_stop_k, p.rack_stop_c = st.rack_stop_stiffness, st.rack_stop_damping
        pt.write_params(p)
        self.actuated = actuators.write_params(p, self.config, self.step_size)
        kind, fields, self._road_table = road_params(self.road)
        p.road_kind = kind
        for name, value in fields.items():
            setattr(p, name, value)
        p.ray_cos, p.ray_sin = np.cos(RAY_ANGLES), np.sin(RAY_ANGLES)
        method = self.integrator_name
        p.method = {"rk4": METHOD_RK4, "am-pece": METHOD_AM_PECE}.get(method, METHOD_AB)
        p.order = {"euler": 1, "ab2": 2, "ab3": 3, "rk4": 1, "am-pece": 3}[method]
        for k in (1, 2, 3):
            p.ab_coef[k - 1, :k] = self.step_size * AB_COEFFICIENTS[k]
        p.ab3, p.am3 = AB_COEFFICIENTS[3], AM3_COEFFICIENTS
        # the names the rest of the code (outputs, body_motion, tests) reads
        self._x = d.x
        self._gear = d.gear
        self._inputs = d.inputs
        self._command = d.command
        self._inputs_eval = d.inputs_eval
        self._A, self._T, self._R, self._rho, self._J, self._m = d.A, d.T, d.R, d.rho, d.J, p.m_body
        self._sur_val, self._sur_d1, self._sur_d2 = d.sur_val, d.sur_d1, d.sur_d2
        self._D_t, self._D_r = d.D_t, d.D_r
        self._spring_length, self._tire_deflection = d.spring_length, d.deflection
        self.last_acc, self.last_wheel_center_world = d.acc, d.wc_world
        self.last = {"fz": d.fz, "fx": d.fx, "fy": d.fy, "mz": d.mz, "slip_ratio": d.slip_ratio,
                     "slip_angle": d.slip_angle, "drive": d.drive, "brake": d.brake_torque,
                     "steer": d.steer, "travel": d.travel}
        self.outputs = ModelOutputs(d)
        # the compiled step for these records' types, called without per-call type dispatch
        self._model_call = entry_point(model_call, self._P, self._D, self._road_table, MODE_STEP)

    # ------------------------------------------------------------------ public API
    @property
    def road(self):
        """The road (fixed at construction: its parameters are compiled into the params)."""
        return self._road

    @property
    def time(self) -> float:
        return self.step_count * self.step_size

    @property
    def step_count(self) -> int:
        """Steps since the reset (counted by the compiled step)."""
        return int(self._dv.step_count)

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()

    def set_inputs(self, steering_wheel_angle: float, throttle: float, brake: float,
                   steering_wheel_rate: float = 0.0) -> None:
        """Driver inputs in force from the next step on (clamped to the physical range).
        ``steering_wheel_rate`` (rad/s): the rate of the steering-wheel angle, for the column
        damper (relative rate); 0 = a held wheel (a command that only gives the angle)."""
        old = self._inputs_t
        new = clamp_inputs(self._lock, old, float(steering_wheel_angle), float(throttle), float(brake))
        rate = float(steering_wheel_rate)
        rate = rate if math.isfinite(rate) else 0.0
        # element by element: ~3x cheaper than a slice assignment from a tuple (per change)
        if new != old:
            self._inputs_t = new
            command = self._command
            command[0], command[1], command[2] = new
            if not self.actuated:             # else the step's actuators move the inputs
                inputs = self._inputs
                inputs[0], inputs[1], inputs[2] = new
            self._dv.inputs_dirty = True      # the step re-evaluates f(x_n) with them
        if rate != self._sw_rate:
            self._sw_rate = rate
            self._dv.steering_wheel_rate = rate
            self._dv.inputs_dirty = True

    @property
    def inputs(self):
        """(steering_wheel_angle, throttle, brake) in force: the commands, or with actuator
        dynamics (config ``actuators``) the actuator positions during the last step."""
        return tuple(float(v) for v in self._inputs)

    def reset(self, pose=None, speed=None) -> None:
        """Back to the initial state: static equilibrium, initial pose and speed. `pose` (x, y,
        yaw) and `speed` (m/s) place this reset elsewhere (/initialpose); the constructor's
        initial_pose and initial_speed stay what a plain reset() returns to."""
        x = self._x
        x[:] = self._x_static
        L = self.L
        px, py, yaw = self.initial_pose if pose is None else (float(v) for v in pose)
        A0 = np.eye(3)
        quat_matrix(x, L.p.start, A0, False)
        rpy = rpy_from_matrix(A0, np.zeros(3))
        x[L.p] = quat_from_rpy(rpy[0], rpy[1], yaw)
        self._origin_height = float(x[2])
        self._dv.origin_height = self._origin_height
        x[0], x[1] = px, py
        V = self.initial_speed if speed is None else float(speed)
        # steady straight running: the velocity horizontal in the world (the chassis is
        # pitched at rest: body-frame (V, 0, 0) would climb), each wheel rolling on its own
        # effective radius at its static load
        A = np.eye(3)
        quat_matrix(x, L.p.start, A, False)
        x[L.v] = A.T @ np.array([V * math.cos(yaw), V * math.sin(yaw), 0.0])
        x[L.w] = 0.0
        x[L.qd] = 0.0
        x[L.qd.start + L.spin0:L.qd.start + L.spin0 + 4] = V / self._rolling_radius_static
        x[L.tire] = 0.0
        self.powertrain.reset()
        self._inputs_t = (0.0, 0.0, 0.0)
        self._inputs[:] = self._inputs_t
        self._sw_rate = 0.0
        self._dv.steering_wheel_rate = 0.0
        self._command[:] = self._inputs_t
        self.set_driver(None)
        # the first gear update picks the gear for the initial speed: done here, so that
        # the outputs at t = 0 already show the torque of that gear
        self._model_call(self._P, self._D, self._road_table, MODE_RESET)
        self.powertrain.gear_index = int(self._dv.gear)

    def step(self) -> None:
        """Advance by exactly one step; raise ModelDiverged if the state leaves the physical range."""
        code = self._model_call(self._P, self._D, self._road_table, MODE_STEP)
        if code:
            raise ModelDiverged(self.time + self.step_size, self._divergence_reason(code))
        self.powertrain.gear_index = self._gear.item()

    def step_block(self, inputs, outputs=None) -> None:
        """One step per row of ``inputs`` ((n, 3): steering wheel angle, throttle, brake),
        each as ``set_inputs(*row)`` + ``step()`` (the same operations, bit for bit), in
        compiled calls of up to BLOCK_CAPACITY steps. ``outputs`` ((n, OUTPUT_SIZE) or None)
        receives the outputs after each step (a row of outputs.OUTPUT_COLUMNS, the inputs in
        force as out_applied_*; ModelOutputs.of_rows names them). On divergence raises
        ModelDiverged as step() would, with ``steps``: the rows run before the failed one
        (their ``outputs`` rows filled)."""
        if self._dv.driver_kind != DRIVER_NONE:
            raise RuntimeError("step_block with a driver set: set_driver(None) first")
        inputs = np.asarray(inputs, dtype=np.float64).reshape(-1, 3)
        self._blocks(len(inputs), outputs, inputs=inputs)

    def set_driver(self, program) -> None:
        """The driver of drive_block: a drivers.DriverProgram, its state from zero; None: none
        (step_block's rows). reset() clears it."""
        dv = self._dv
        dv.driver_state[:] = 0.0
        dv.driver_params[:] = 0.0
        if program is None:
            dv.driver_kind = DRIVER_NONE
            return
        dv.driver_params[:len(program.params)] = program.params
        dv.driver_kind = program.kind

    def drive_block(self, n: int, outputs=None, commands=None) -> None:
        """``n`` steps, each after the commands of the driver (set_driver) as set_inputs(*cmd)
        + step() after ``driver(t, self.outputs, h)`` would be (drivers.py: bit for bit),
        compiled, no Python call per step. ``outputs`` as step_block's; ``commands`` ((n, 3) or
        None) receives the driver's commands of each step. Divergence as step_block."""
        if self._dv.driver_kind == DRIVER_NONE:
            raise RuntimeError("drive_block without a driver: set_driver(program) first")
        self._blocks(int(n), outputs, commands=commands)

    def _blocks(self, n, outputs, inputs=None, commands=None) -> None:
        dv = self._dv
        block_in, block_out = dv.block_inputs, dv.block_out
        for i in range(0, n, BLOCK_CAPACITY):
            m = min(BLOCK_CAPACITY, n - i)
            if inputs is not None:
                block_in[:m] = inputs[i:i + m]
            dv.block_n = m
            code = self._model_call(self._P, self._D, self._road_table, MODE_BLOCK)
            done = int(dv.block_done)
            if outputs is not None:
                outputs[i:i + done] = block_out[:done]
            if commands is not None:
                commands[i:i + done] = block_in[:done]
            # the Python mirrors of what the block set (set_inputs, step)
            self._inputs_t = tuple(self._command.tolist())
            self._sw_rate = float(dv.steering_wheel_rate)
            self.powertrain.gear_index = int(dv.block_gear)
            if code:
                err = ModelDiverged(self.time + self.step_size, self._divergence_reason(code))
                err.steps = i + done
                raise err

    @property
    def output_row(self) -> np.ndarray:
        """The outputs now as one row (OUTPUT_SIZE float64, outputs.OUTPUT_COLUMNS): a view
        of the model's out_* fields, which the record holds side by side in that order."""
        row = self.__dict__.get("_output_row")
        if row is None:
            fields = self._D.dtype.fields
            at = fields["out_" + OUTPUT_FIELDS[0][0]][1]
            last = fields["out_" + OUTPUT_FIELDS[-1][0]]
            if last[1] + last[0].itemsize - at != 8 * OUTPUT_SIZE:
                raise RuntimeError("the out_* fields are not one float64 row")   # layout changed
            row = self._output_row = np.ndarray((OUTPUT_SIZE,), np.float64, self._D, at)
        return row

    def _divergence_reason(self, code) -> str:
        value = float(self._dv.diverged_value)
        return {NON_FINITE: "non-finite state",
                CHASSIS_SPEED: f"chassis speed {value:.1f} m/s out of range",
                CHASSIS_RATE: f"chassis angular velocity {value:.1f} rad/s out of range",
                RELATIVE_RATE: "relative velocity out of range",
                FAR_OUT_OF_RANGE: self._far_out_of_range_reason(value)}[code]

    def _far_out_of_range_reason(self, value) -> str:
        k, j = divmod(int(self._dv.diverged_corner), 2)
        lo, hi = self.surrogates.lo[k, j], self.surrogates.hi[k, j]
        corner = ("FL", "FR", "RL", "RR")[k]
        what = ("travel" if j == 0 else "steer/roll", "m" if j == 0 else "rad")
        return (f"suspension {corner} {what[0]} {value:.3f} {what[1]} far outside its kinematic fit range "
                f"[{lo:.3f}, {hi:.3f}] (the vehicle file's travel_range / steer_range)")

    def _project(self, x) -> None:
        """Keep the chassis quaternion unit length (for integrators outside the model)."""
        p = x[self.L.p]
        p /= np.sqrt(p @ p)

    # ------------------------------------------------------------------ equations of motion
    def _derivative(self, x: np.ndarray, out: np.ndarray) -> None:
        """out = x' = f(x) (stages.derivative) with the inputs in force and the engaged gear;
        x and out C-contiguous float64 (n,)."""
        dv = self._dv
        dv.gear = self.powertrain.gear_index
        dv.x_query[:] = x
        self._model_call(self._P, self._D, self._road_table, MODE_DERIVATIVE)
        out[:] = dv.f_query

    def body_motion(self, x: np.ndarray | None = None) -> dict:
        """Kinematics of every body at state x, from the velocity transformation (eq. 4-5).

        For verification (finite differences of positions against B matrices and D
        terms). Returns world-frame arrays over the 10 bodies (4 carriers, 4 wheels,
        rack, pinion): ``position`` (10,3), ``rotation`` (10,3,3) body -> world (the
        wheels include their spin angle; rack/pinion rotations are the chassis'),
        ``velocity``, ``angular_velocity``, ``acceleration``, ``angular_acceleration``.
        """
        x = self._x if x is None else x
        L = self.L
        xdot = np.zeros(L.n)
        self._derivative(x, xdot)
        A = self._A.copy()
        w = x[L.w]
        q, qd, qdd = x[L.q], x[L.qd], xdot[L.qd]
        Y1 = self.last_acc
        rho = self._rho
        Tq, Rq = self._T[:, :, :L.nq], self._R[:, :, :L.nq]
        vel = x[L.v] + cross(w, rho) + Tq @ qd
        omega = w + Rq @ qd
        acc = Y1[:3] + cross(Y1[3:], rho) + Tq @ qdd + self._D_t
        alpha = Y1[3:] + Rq @ qdd + self._D_r
        C = self._sur_val[:, _ROT].reshape(4, 3, 3)
        rot = np.repeat(A[None], N_BODIES, axis=0)
        rot[0:4] = A @ C
        spin = q[L.spin0:L.spin0 + 4]
        for k in range(4):   # wheel = carrier rotated by the spin angle about its y axis
            c, s = np.cos(spin[k]), np.sin(spin[k])
            rot[4 + k] = rot[k] @ np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        return {"position": x[L.r] + rho @ A.T, "rotation": rot, "velocity": vel @ A.T,
                "angular_velocity": omega @ A.T, "acceleration": acc @ A.T,
                "angular_acceleration": alpha @ A.T}

    # ------------------------------------------------------------------ static equilibrium
    def _static_equilibrium(self) -> np.ndarray:
        """Static equilibrium at rest with the brakes on (Newton on the accelerations).

        Unknowns: chassis height, roll, pitch and every relative position except the
        spins (travel, steer, pinion); equations: the matching accelerations of eq. 7-9
        at zero velocity (the tie-rod constraints close through gamma's Baumgarte
        term, so zero steer accelerations also mean Phi = 0). x, y and yaw are free.
        The Jacobian is by central differences; a few kinetic-damping steps polish the
        result if Newton stalls. Returns the state vector at rest.
        """
        L = self.L
        x = np.zeros(L.n)
        x[L.p] = (1.0, 0.0, 0.0, 0.0)
        x[2] = self.cg[2]
        self._inputs[:] = (0.0, 0.0, 1.0)
        spin = set(range(L.spin0, L.spin0 + 4))
        rel = [i for i in range(L.nq) if i not in spin]
        f = np.zeros(L.n)
        acc_idx = np.r_[L.v.start + 2, L.w.start, L.w.start + 1, [L.qd.start + i for i in rel]]

        def put(xv, z):
            xv[2] = z[0]
            xv[L.p] = quat_from_rpy(z[1], z[2], 0.0)
            xv[L.q.start + np.array(rel)] = z[3:]

        def residual(z):
            put(x, z)
            self._derivative(x, f)
            return f[acc_idx].copy()

        z = np.zeros(3 + len(rel))
        z[0] = self.cg[2]
        r = residual(z)
        eps = 1e-6
        J = np.zeros((len(z), len(z)))
        for _ in range(30):
            if np.abs(r).max() < 1e-9:
                break
            for j in range(len(z)):
                dz = np.zeros_like(z)
                dz[j] = eps
                J[:, j] = (residual(z + dz) - residual(z - dz)) / (2 * eps)
            step = np.linalg.lstsq(J, -r, rcond=None)[0]
            lam = 1.0
            for _ in range(20):          # backtracking line search
                r_new = residual(z + lam * step)
                if np.abs(r_new).max() < np.abs(r).max() or lam < 1e-3:
                    break
                lam *= 0.5
            z += lam * step
            r = r_new
        put(x, z)
        self._derivative(x, f)
        self._rolling_radius_static = self._dv.rolling_radius.copy()     # (4,), m
        self._inputs[:] = 0.0
        return x.copy()
