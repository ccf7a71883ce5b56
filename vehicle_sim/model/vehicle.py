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

import json
import math
import os

import numpy as np

from .brakes import Brakes
from .config import load_vehicle_config
from .force_elements import AntiRollBar, SuspensionForces
from .integrators import make_integrator
from .outputs import ModelOutputs
from .powertrain import Powertrain
from .road import road_from_spec
from .spatial import cross, quat_from_rpy, quat_rate, quat_to_matrix, rpy_from_matrix, skew_batch, vee_skew
from .steering import SteeringSystem
from .suspension import make_suspension
from .suspension.surrogate import CornerSurrogates
from .tire.gim import GimTire

GRAVITY = 9.80665  # m/s^2

# channel layout of the suspension surrogate (docs/ARCHITECTURE.md)
_WC, _ROT, _SPRING, _DAMPER, _TIEROD = slice(0, 3), slice(3, 12), slice(12, 15), slice(15, 18), slice(18, 21)

N_CARRIER, N_WHEEL = 0, 4        # body index offsets: carriers 0-3, wheels 4-7
B_RACK, B_PINION, N_BODIES = 8, 9, 10


_SURROGATE_CACHE: dict = {}


def _surrogates(axles, front, rear) -> CornerSurrogates:
    """Fit the suspension surrogates once per distinct pair of axle sections (per process)."""
    key = json.dumps(axles, sort_keys=True, default=str)
    sur = _SURROGATE_CACHE.get(key)
    if sur is None:
        sur = _SURROGATE_CACHE[key] = CornerSurrogates(front, rear)
    return sur    # shared: evaluate() is re-entrant only in the sense of sequential calls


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
    jit : bool or None
        Compiled (numba) derivative from ``model.fast``: None = when numba is installed and
        VEHICLE_SIM_JIT is not 0 (default), False = the numpy reference path, True =
        required. Both paths give the same numbers (test_fast_derivative.py).
    """

    def __init__(self, config, integrator: str = "ab2", step: float = 0.002, road=None,
                 initial_speed: float = 0.0, initial_pose=(0.0, 0.0, 0.0), jit=None):
        if isinstance(config, (str, os.PathLike)):
            config = load_vehicle_config(config)
        self.config = config
        self.step_size = float(step)
        self.integrator_name = integrator
        if road is None or isinstance(road, (str, dict)):
            road = road_from_spec(road or "flat")
        self.road = road
        if not np.isfinite(initial_speed):
            raise ValueError(f"initial_speed must be finite, got {initial_speed!r}")
        self.initial_speed = float(initial_speed)
        self.initial_pose = tuple(float(v) for v in initial_pose)

        axles = config["axles"]
        self.front = make_suspension(axles["front"])
        self.rear = make_suspension(axles["rear"])
        self.surrogates = _surrogates(axles, self.front, self.rear)
        self.tire = GimTire.from_config(config)
        self.suspension_forces = SuspensionForces.from_config(config)
        self.antiroll = AntiRollBar.from_config(config)
        self.powertrain = Powertrain.from_config(config)
        self.brakes = Brakes.from_config(config)
        self.steering = SteeringSystem.from_config(config)
        self.L = _Layout(self.front, self.rear)
        self.n_coordinates = 6 + self.L.nq
        self._spin_rate_slice = slice(self.L.qd.start + self.L.spin0, self.L.qd.start + self.L.spin0 + 4)
        self.n_constraints = 2 if self.front.steered else 0
        self.dof = self.n_coordinates - self.n_constraints
        self._build_constants()
        self._allocate()
        self.outputs = ModelOutputs()
        self._inputs = np.zeros(3)       # steering wheel angle, throttle, brake (in force)
        self._inputs_eval = np.full(3, np.nan)
        self._inputs_t = (0.0, 0.0, 0.0)      # the same values as Python floats
        self._inputs_version = 0              # bumped by every change of the inputs
        self._eval_version = -1               # the version f(x_n) was evaluated with
        self._lock = float(self.steering.steering_wheel_lock)
        self.jit = False
        self._fast = None
        if jit is not False:
            from .fast import make_derivative
            self._fast = make_derivative(self)
            if self._fast is None and jit:
                raise ValueError("jit=True but the compiled model is unavailable "
                                 "(numba missing, VEHICLE_SIM_JIT=0 or an unsupported subsystem)")
            if self._fast is not None:
                self._derivative = self._fast        # the numpy reference stays type(self)._derivative
                self.jit = True
        self._integ = make_integrator(integrator, self._derivative, self._project, self.L.n, self.step_size)
        if self.jit:
            from .fast.stepping import ab_update_project, shift_history
            self._integ.fused, self._integ.shift = ab_update_project, shift_history
            self._integ.quaternion_start = self.L.p.start
        self._x = np.zeros(self.L.n)
        self._x_static = self._static_equilibrium()
        if self._fast is not None:
            from .fast import make_step_tail
            tail = make_step_tail(self, self._fast)
            if tail is not None:
                self._update_outputs = tail.update_outputs
                self._check_state = tail.check_state
        self._backup = np.zeros(self.L.n)
        self._spin_rate_view = self._x[self._spin_rate_slice]     # the state never reallocates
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
        # brake stick time constant: well inside every method's stability region
        self.brake_stick_time = 4.0 * self.step_size

    def _steer_sign(self) -> float:
        """+1 if moving the rack to +y steers the front wheels left, else -1."""
        if not self.front.steered:
            return 1.0
        if hasattr(self.front, "steer_for_rack"):
            d = self.front.steer_for_rack(0, 0.0, 1e-3)
            return 1.0 if d > 0.0 else -1.0
        return 1.0

    def _allocate(self):
        L, nb = self.L, N_BODIES
        self._A = np.eye(3)
        self._X = np.zeros((4, 2))
        self._Xd = np.zeros((4, 2))
        self._qx = np.zeros(L.nq + 1)    # q, qd with the dummy (always 0) coordinate appended
        self._qdx = np.zeros(L.nq + 1)
        self._T = np.zeros((nb, 3, L.nq + 1))
        self._R = np.zeros((nb, 3, L.nq + 1))
        self._rho = np.zeros((nb, 3))
        self._J = np.zeros((nb, 3, 3))
        self._m = np.zeros(nb)
        self._m[N_CARRIER:N_CARRIER + 4] = self.m_unsprung
        self._m[B_RACK] = self.rack_mass
        self._skew = np.zeros((nb, 3, 3))
        self._Q = np.zeros(L.nq + 1)
        self._G = np.zeros((2, L.nq + 1))
        self._gamma = np.zeros(2)
        self._Mg = np.zeros((6, 6))
        self._Fg = np.zeros(6)
        self._Pg = np.zeros((L.nq, 6))
        self._F = np.zeros((nb, 3))     # applied forces on bodies, chassis axes
        self._N = np.zeros((nb, 3))     # applied torques about body reference points
        self._Jp_local = self.pinion_inertia * np.outer(self.pinion_axis, self.pinion_axis)
        self._J[B_PINION] = self._Jp_local
        self._dz_design = self.wheel_center_design[:, 2].copy()
        # captured quantities of the last evaluation (for outputs)
        self.last = {k: np.zeros(4) for k in (
            "fz", "fx", "fy", "mz", "slip_ratio", "slip_angle", "drive", "brake", "steer", "travel")}
        self.last_acc = np.zeros(6)
        self.last_wheel_center_world = np.zeros((4, 3))
        self._spring_force = np.zeros(4)
        self._damper_force = np.zeros(4)
        self._drive = np.zeros(4)
        self._brake_cap = np.zeros(4)
        self._contact = None

    # ------------------------------------------------------------------ public API
    @property
    def time(self) -> float:
        return self.step_count * self.step_size

    @property
    def state(self) -> np.ndarray:
        return self._x.copy()

    def set_inputs(self, steering_wheel_angle: float, throttle: float, brake: float) -> None:
        """Driver inputs in force from the next step on (clamped to the physical range)."""
        lock = self._lock
        old = self._inputs_t
        sw, th, br = float(steering_wheel_angle), float(throttle), float(brake)
        new = (min(lock, max(-lock, sw)) if math.isfinite(sw) else old[0],
               min(1.0, max(0.0, th)) if math.isfinite(th) else old[1],
               min(1.0, max(0.0, br)) if math.isfinite(br) else old[2])
        if new != old:
            self._inputs_t = new
            self._inputs[:] = new
            self._inputs_version += 1

    @property
    def inputs(self):
        """(steering_wheel_angle, throttle, brake) in force."""
        return tuple(float(v) for v in self._inputs)

    def reset(self) -> None:
        """Back to the initial state: static equilibrium, initial pose and speed."""
        x = self._x
        x[:] = self._x_static
        L = self.L
        px, py, yaw = self.initial_pose
        A0 = np.eye(3)
        quat_to_matrix(x[L.p], A0)
        rpy = rpy_from_matrix(A0, np.zeros(3))
        x[L.p] = quat_from_rpy(rpy[0], rpy[1], yaw)
        self._origin_height = float(x[2])
        x[0], x[1] = px, py
        V = self.initial_speed
        x[L.v] = (V, 0.0, 0.0)
        x[L.w] = 0.0
        x[L.qd] = 0.0
        radius = self._rolling_radius_static
        x[L.qd.start + L.spin0:L.qd.start + L.spin0 + 4] = V / radius
        x[L.tire] = 0.0
        self.step_count = 0
        self.powertrain.reset()
        # the first update() picks the gear for the initial speed: do it now, so that the
        # outputs at t = 0 already show the torque of that gear
        self.powertrain.update(x[self._spin_rate_slice], self.step_size)
        self._inputs_t = (0.0, 0.0, 0.0)
        self._inputs[:] = self._inputs_t
        self._integ.start(x)
        self._inputs_eval[:] = self._inputs
        self._inputs_version += 1
        self._eval_version = self._inputs_version
        self._update_outputs()

    def step(self) -> None:
        """Advance by exactly one step; raise ModelDiverged if the state leaves the physical range."""
        x = self._x
        pt = self.powertrain
        gear = pt.gear_index
        pt.update(self._spin_rate_view, self.step_size)
        if self._inputs_version != self._eval_version or pt.gear_index != gear:
            # inputs or the gear changed: f(x_n) must see what is in force during this step
            self._inputs_eval[:] = self._inputs
            self._eval_version = self._inputs_version
            self._integ.refresh(x)
        backup = self._backup
        backup[:] = x
        try:
            if self.jit:
                self._integ.step(x)
            else:
                with np.errstate(all="ignore"):
                    self._integ.step(x)
            reason = self._check_state(x)
        except (FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
            reason = f"{type(exc).__name__}: {exc}"
        if reason:
            x[:] = backup
            raise ModelDiverged(self.time + self.step_size, reason)
        self.step_count += 1
        self._update_outputs()

    # ------------------------------------------------------------------ state checks
    def _check_state(self, x) -> str:
        if not np.all(np.isfinite(x)):
            return "non-finite state"
        L = self.L
        if np.abs(x[L.v]).max() > 150.0:
            return f"chassis speed {np.abs(x[L.v]).max():.1f} m/s out of range"
        if np.abs(x[L.w]).max() > 50.0:
            return f"chassis angular velocity {np.abs(x[L.w]).max():.1f} rad/s out of range"
        if np.abs(x[L.qd]).max() > 2000.0:
            return "relative velocity out of range"
        if self.surrogates.out_of_range.any() and self._far_out_of_range(x):
            return "suspension travel far outside its kinematic range"
        return ""

    def _far_out_of_range(self, x) -> bool:
        q = x[self.L.q]
        lo, hi = self.surrogates.lo, self.surrogates.hi
        X = np.where(self.L.var_used, np.append(q, 0.0)[self.L.var], 0.0)
        span = hi - lo
        return bool(np.any((X < lo - 0.5 * span) | (X > hi + 0.5 * span)))

    def _project(self, x) -> None:
        """Keep the chassis quaternion unit length after each step."""
        p = x[self.L.p]
        p /= np.sqrt(p @ p)

    # ------------------------------------------------------------------ equations of motion
    def _derivative(self, x: np.ndarray, out: np.ndarray) -> None:
        """x' = f(x): positions' rates and the accelerations of eq. 7-9."""
        L = self.L
        nq = L.nq
        A = quat_to_matrix(x[L.p] / np.sqrt(x[L.p] @ x[L.p]), self._A)
        q = x[L.q]
        qd = x[L.qd]
        v = x[L.v]
        w = x[L.w]
        tire_state = x[L.tire].reshape(4, 2)
        sw_angle, throttle, brake = self._inputs

        # --- suspension super-elements: carrier poses and derivatives (eq. 3-5)
        qx, qdx = self._qx, self._qdx
        qx[:nq] = q
        qdx[:nq] = qd
        X, Xd = self._X, self._Xd
        np.take(qx, L.var, out=X)
        np.take(qdx, L.var, out=Xd)
        val, d1, d2 = self._sur_val, self._sur_d1, self._sur_d2
        self.surrogates.evaluate(X, val, d1, d2)
        rho_c = val[:, _WC] - self.cg                         # carrier CG = wheel centre
        C = val[:, _ROT].reshape(4, 3, 3)
        dC = d1[:, _ROT, :].reshape(4, 3, 3, 2)
        Pj = d1[:, _WC, :]                                    # d rho / d x   (4,3,2)
        XdXd = Xd[:, :, None] * Xd[:, None, :]                # (4,2,2)
        acc_pos = np.einsum("kcij,kij->kc", d2[:, _WC], XdXd)  # (d/dt T) q'
        CT = np.swapaxes(C, 1, 2)
        H = vee_skew(np.einsum("kabj,kbc->kjac", dC, CT), np.zeros((4, 2, 3)))  # (4,2,3): per var
        d2C = d2[:, _ROT].reshape(4, 3, 3, 2, 2)
        Cdd = np.einsum("kabij,kij->kab", d2C, XdXd)
        acc_rot = vee_skew(Cdd @ CT, np.zeros((4, 3)))         # (d/dt R) q' of the carriers
        u = C[:, :, 1]                                         # spin axes (chassis axes)
        heading = C[:, :, 0]

        # --- body Jacobians T (translation) and R (rotation) w.r.t. q (dummy column last)
        T, R = self._T, self._R
        T[:] = 0.0
        R[:] = 0.0
        rows = np.arange(4)
        for j in range(2):
            cols = L.var[:, j]
            T[rows, :, cols] = Pj[:, :, j]
            T[rows + N_WHEEL, :, cols] = Pj[:, :, j]
            R[rows, :, cols] = H[:, j, :]
            R[rows + N_WHEEL, :, cols] = H[:, j, :]
        spin_cols = L.spin0 + rows
        R[rows + N_WHEEL, :, spin_cols] = u
        T[B_RACK, 1, L.pinion] = self.rack_gain
        R[B_PINION, :, L.pinion] = self.pinion_axis
        T[:, :, L.dummy] = 0.0
        R[:, :, L.dummy] = 0.0
        Tq, Rq = T[:, :, :nq], R[:, :, :nq]

        rho = self._rho
        rho[0:4] = rho_c
        rho[4:8] = rho_c
        rack_s = self.rack_gain * q[L.pinion]
        rho[B_RACK] = self.rack_center
        rho[B_RACK, 1] += rack_s
        rho[B_PINION] = self.rack_center

        # --- velocities and quadratic-velocity terms D (eq. 5)
        Tqd = Tq @ qd                                          # (nb,3) relative linear velocities
        Rqd = Rq @ qd                                          # (nb,3) relative angular velocities
        w_x_rho = cross(w, rho)
        vel_b = v + w_x_rho + Tqd                              # absolute, chassis axes
        omega_b = w + Rqd
        D_t = 2.0 * cross(w, Tqd) + cross(w, w_x_rho)
        D_t[0:8] += np.concatenate((acc_pos, acc_pos))
        D_r = cross(w, Rqd)
        D_r[0:4] += acc_rot
        spin_rate = qd[L.spin0:L.spin0 + 4]
        D_r[4:8] += acc_rot + cross(Rqd[0:4], u) * spin_rate[:, None]

        # --- inertia of each body in chassis axes
        J, m = self._J, self._m
        J[0:4] = C @ self.J_carrier_local @ CT
        J[4:8] = self.spin_inertia[:, None, None] * (u[:, :, None] * u[:, None, :])

        # --- applied forces
        g_c = -GRAVITY * A[2]                                  # gravity in chassis axes (A^T e_z)
        F, Nt = self._F, self._N
        F[:] = m[:, None] * g_c
        Nt[:] = 0.0
        Q = self._Q
        Q[:] = 0.0

        # tires (contact in world axes)
        r_world = x[L.r]
        wc_world = r_world + rho_c @ A.T
        u_world = u @ A.T
        c = self.road.contact(wc_world, u_world, self.tire.R0, self._contact_buffers())
        n_world, x_c, y_c = c.normal, c.forward, c.lateral
        v_wc_world = vel_b[0:4] @ A.T
        arm_world = c.contact_point - wc_world
        v_cp_world = v_wc_world + cross(omega_b[0:4] @ A.T, arm_world)
        v_x = np.einsum("ki,ki->k", v_wc_world, x_c)
        v_y = np.einsum("ki,ki->k", v_cp_world, y_c)
        defl_rate = -np.einsum("ki,ki->k", v_wc_world, n_world)
        camber = c.inclination
        tr = self.tire.evaluate(c.deflection, defl_rate, v_x, v_y, spin_rate, camber,
                                tire_state, self.step_size)
        f_world = tr.fx[:, None] * x_c + tr.fy[:, None] * y_c + tr.fz[:, None] * n_world
        m_world = cross(arm_world, f_world) + tr.mz[:, None] * n_world + tr.my[:, None] * u_world
        F[0:4] += f_world @ A                                  # world -> chassis: A^T f
        Nt[4:8] += m_world @ A

        # coil springs, dampers and stops: Q = F_el dl/dq (virtual work, + pushes apart)
        e_s = val[:, _SPRING] - self.spring_upper
        l_s = np.sqrt(np.einsum("ki,ki->k", e_s, e_s))
        ls_x = np.einsum("ki,kij->kj", e_s / l_s[:, None], d1[:, _SPRING, :])
        self.suspension_forces.spring_force(l_s, self._spring_force)
        e_d = val[:, _DAMPER] - self.damper_upper
        l_d = np.sqrt(np.einsum("ki,ki->k", e_d, e_d))
        ld_x = np.einsum("ki,kij->kj", e_d / l_d[:, None], d1[:, _DAMPER, :])
        ld_rate = np.einsum("kj,kj->k", ld_x, Xd)
        self.suspension_forces.damper_force(l_d, self.damper_design_length, ld_rate, self._damper_force)
        gen = self._spring_force[:, None] * ls_x + self._damper_force[:, None] * ld_x
        # anti-roll bars: V = k/2 (dz_L - dz_R)^2 on wheel-centre vertical travel
        dz = val[:, 2] - self._dz_design
        bar_l, bar_r = self.antiroll.forces(dz[0::2], dz[1::2])   # per axle, on left/right wheels
        gen[0::2] += bar_l[:, None] * d1[0::2, 2, :]
        gen[1::2] += bar_r[:, None] * d1[1::2, 2, :]
        Q += np.bincount(L.var.ravel(), weights=gen.ravel(), minlength=nq + 1)

        # driveline and brakes on the spin coordinates (internal carrier-wheel torques)
        drive = self.powertrain.drive_torques(throttle, spin_rate, self._drive)
        cap = self.brakes.capacity(brake, self._brake_cap)
        tire_spin_torque = np.einsum("ki,ki->k", Nt[4:8], u)
        # Coulomb brake, semi-implicit: the torque that brings the wheel to rest relative to
        # the carrier within brake_stick_time, limited by the capacity (stiff stick mode).
        need = -self.spin_inertia * spin_rate / self.brake_stick_time - drive - tire_spin_torque
        brake_t = np.clip(need, -cap, cap)
        Q[L.spin0:L.spin0 + 4] += drive + brake_t
        # steering column: steering wheel (position input) -> torsion spring -> pinion
        Q[L.pinion] += self.steering.column_torque(sw_angle, 0.0, q[L.pinion], qd[L.pinion])

        # --- tie-rod constraints Phi = (|e|^2 - L^2) / 2L, G = dPhi/dq, gamma (eq. 6-8)
        G, gamma = self._G, self._gamma
        if self.front.steered:
            G[:] = 0.0
            e = val[0:2, _TIEROD] - self.tie_rod_inner
            e[:, 1] -= rack_s
            Lt = self.tie_rod_length
            dp = d1[0:2, _TIEROD, :]
            ge = np.einsum("ki,kij->kj", e, dp) / Lt[:, None]
            for j in range(2):
                G[rows[:2], L.var[:2, j]] += ge[:, j]
            G[:, L.pinion] = -e[:, 1] * self.rack_gain / Lt
            G[:, L.dummy] = 0.0
            e_dot = np.einsum("kij,kj->ki", dp, Xd[0:2])
            e_dot[:, 1] -= self.rack_gain * qd[L.pinion]
            phi = (np.einsum("ki,ki->k", e, e) - Lt ** 2) / (2.0 * Lt)
            phi_dot = np.einsum("ki,ki->k", e, e_dot) / Lt
            e_dd = np.einsum("kcij,kij->kc", d2[0:2, _TIEROD], XdXd[0:2])
            gamma[:] = (-(np.einsum("ki,ki->k", e_dot, e_dot) + np.einsum("ki,ki->k", e, e_dd)) / Lt
                        - 2.0 * self.baumgarte_alpha * phi_dot - self.baumgarte_beta ** 2 * phi)
        Gq = G[:, :nq]

        # --- assembly (eq. 6 -> 7)
        rho_sk = skew_batch(rho, self._skew)
        S = m @ rho                                           # first moment of the bodies
        Mg = self._Mg
        Mg[:3, :3] = np.eye(3) * (self.m_chassis + m.sum())
        S_sk = skew_batch(S, np.zeros((3, 3)))
        Mg[:3, 3:] = -S_sk
        Mg[3:, :3] = S_sk
        mr2 = np.einsum("b,bi,bi->b", m, rho, rho)
        Mg[3:, 3:] = (self.J_chassis + J.sum(axis=0) + np.eye(3) * mr2.sum()
                      - np.einsum("b,bi,bj->ij", m, rho, rho))
        mT = m[:, None, None] * Tq                            # (nb,3,nq)
        JR = J @ Rq                                           # (nb,3,nq)
        Pg = self._Pg
        Pg[:, :3] = mT.sum(axis=0).T
        Pg[:, 3:] = (np.swapaxes(JR, 1, 2) - np.swapaxes(mT, 1, 2) @ rho_sk).sum(axis=0)
        nb3 = 3 * N_BODIES
        Mp = Tq.reshape(nb3, nq).T @ mT.reshape(nb3, nq) + Rq.reshape(nb3, nq).T @ JR.reshape(nb3, nq)
        Jw = np.einsum("bij,bj->bi", J, omega_b)
        f_b = F - m[:, None] * D_t
        n_b = Nt - np.einsum("bij,bj->bi", J, D_r) - cross(omega_b, Jw)
        Fg = self._Fg
        Fg[:3] = self.m_chassis * g_c + f_b.sum(axis=0)
        Fg[3:] = -cross(w, self.J_chassis @ w) + (cross(rho, f_b) + n_b).sum(axis=0)
        tau = Q[:nq] + np.einsum("bin,bi->n", Tq, f_b) + np.einsum("bin,bi->n", Rq, n_b)

        # --- reduction (eq. 8-9): 6x6 for the chassis, then the relative accelerations
        Mp_inv = np.linalg.inv(Mp)
        if self.n_constraints:
            MiGt = Mp_inv @ Gq.T                               # (nq,2)
            W = Gq @ MiGt                                      # (2,2)
            W_inv = np.linalg.inv(W)
            Nmat = Mp_inv - MiGt @ W_inv @ MiGt.T
            c_term = MiGt @ (W_inv @ gamma)
        else:
            Nmat, c_term = Mp_inv, np.zeros(nq)
        NPg = Nmat @ Pg
        Y1 = np.linalg.solve(Mg - Pg.T @ NPg, Fg - Pg.T @ (Nmat @ tau + c_term))
        qdd = Nmat @ (tau - Pg @ Y1) + c_term

        # --- state derivative
        out[L.r] = A @ v
        quat_rate(x[L.p], w, out[L.p])
        out[L.q] = qd
        out[L.v] = Y1[:3] - cross(w, v)
        out[L.w] = Y1[3:]
        out[L.qd] = qdd
        out[L.tire] = tr.state_derivative.ravel()

        # --- capture for outputs (cheap copies into preallocated buffers)
        last = self.last
        last["fz"][:] = tr.fz
        last["fx"][:] = tr.fx
        last["fy"][:] = tr.fy
        last["mz"][:] = tr.mz
        last["slip_ratio"][:] = tr.slip_ratio
        last["slip_angle"][:] = tr.slip_angle
        last["drive"][:] = drive
        last["brake"][:] = brake_t
        last["steer"][:] = np.arctan2(heading[:, 1], heading[:, 0])
        last["travel"][:] = dz
        self.last_acc[:] = Y1
        self._D_t, self._D_r = D_t, D_r
        self._spring_length, self._tire_deflection = l_s, c.deflection
        self.last_wheel_center_world[:] = wc_world
        self._last_rolling_radius = tr.effective_rolling_radius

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

    def _contact_buffers(self):
        if self._contact is None:
            self._contact = self.road.make_contact_buffers() if hasattr(self.road, "make_contact_buffers") else None
        return self._contact

    # ------------------------------------------------------------------ outputs
    def _update_outputs(self) -> None:
        o, x, L = self.outputs, self._x, self.L
        A = quat_to_matrix(x[L.p], self._A)
        o.time[()] = self.time
        o.position[:] = x[L.r]
        o.position[2] -= self._origin_height
        p = x[L.p]
        o.orientation[:] = (p[1], p[2], p[3], p[0])
        rpy_from_matrix(A, o.rpy)
        o.velocity[:] = x[L.v]
        o.angular_velocity[:] = x[L.w]
        o.acceleration[:] = self.last_acc[:3]
        o.angular_acceleration[:] = self.last_acc[3:]
        w, alpha, r = x[L.w], self.last_acc[3:], self.imu_offset
        a_imu = self.last_acc[:3] + cross(alpha, r) + cross(w, cross(w, r))
        o.imu_specific_force[:] = a_imu + GRAVITY * A[2]      # minus gravity (in chassis axes)
        o.imu_angular_velocity[:] = w
        o.speed[()] = np.sqrt(x[L.v] @ x[L.v])
        s0 = L.spin0
        o.wheel_spin_angle[:] = x[L.q][s0:s0 + 4]
        o.wheel_spin_rate[:] = x[L.qd][s0:s0 + 4]
        last = self.last
        o.wheel_drive_torque[:] = last["drive"]
        o.wheel_brake_torque[:] = last["brake"]
        o.steer_angle[:] = last["steer"]
        o.suspension_travel[:] = last["travel"]
        o.pinion_angle[()] = x[L.q][L.pinion]
        o.tire_normal_load[:] = last["fz"]
        o.tire_slip_ratio[:] = last["slip_ratio"]
        o.tire_slip_angle[:] = last["slip_angle"]
        o.tire_fx[:] = last["fx"]
        o.tire_fy[:] = last["fy"]
        o.tire_mz[:] = last["mz"]
        o.applied_steering_wheel_angle[()] = self._inputs_eval[0]
        o.applied_throttle[()] = self._inputs_eval[1]
        o.applied_brake[()] = self._inputs_eval[2]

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
        self._rolling_radius_static = float(np.mean(self._last_rolling_radius))
        self._inputs[:] = 0.0
        return x.copy()
