"""``FastDerivative(model)``: VehicleModel._derivative through the compiled kernels.

It reads the model's constants once (surrogate monomials, scales, tire, spring, damper,
stop, bar, brake, steering and powertrain parameters) into one flat constant array and
re-binds the model's per-evaluation buffers (``_T``, ``_R``, ``_rho``, ``last[...]``,
``last_acc``, the tire result, the contact result, ...) to views of one flat work array
that the kernel fills, so every value the numpy path leaves behind for the outputs and
for ``body_motion`` is left in the same model attribute by this path too. The numpy
path keeps working on the re-bound buffers (they are ordinary arrays of the same
shapes), so the two can be mixed freely.

The per-step state (inputs in force, engaged gear) is read at every call; a call at
the same state as the previous one (an integrator's ``refresh`` after an input change)
recomputes only the input-dependent part (driveline, brakes, column, right-hand sides
and solves) and reuses the rest from that call's work space. Constants
are read at construction: call ``refresh_constants()`` after changing a parameter of
a live model. Flat road: one compiled call; any other road: compiled kinematics ->
``road.contact`` (numpy) -> compiled forces and solve.
"""

from __future__ import annotations

import numpy as np

from . import kernels as kn
from ..powertrain import Powertrain
from ..tire.gim import GimTire
from ..brakes import Brakes
from ..steering import SteeringSystem
from ..force_elements import AntiRollBar, SuspensionForces


class NotSupported(ValueError):
    """The model uses something the compiled path does not implement."""


def _check_supported(model):
    if type(model.tire) is not GimTire:
        raise NotSupported(f"tire model {type(model.tire).__name__}")
    for attr, cls in (("powertrain", Powertrain), ("brakes", Brakes), ("steering", SteeringSystem),
                      ("antiroll", AntiRollBar), ("suspension_forces", SuspensionForces)):
        if type(getattr(model, attr)) is not cls:
            raise NotSupported(f"{attr} type {type(getattr(model, attr)).__name__}")
    if model._T.shape[0] != 10 or model.n_constraints not in (0, 2):
        raise NotSupported("body / constraint layout")
    if model._sur_val.shape != (4, 21):
        raise NotSupported("surrogate channel layout")
    if not hasattr(model.road, "contact"):
        raise NotSupported("road without contact()")


class _Packer:
    """Flat array with named slots; offsets indexed by the kernels' slot constants."""

    def __init__(self, n_slots):
        self.offsets = np.zeros(n_slots, dtype=np.int64)
        self.sizes = {}
        self.parts = []
        self.n = 0

    def add(self, slot, value=None, size=None):
        value = None if value is None else np.ascontiguousarray(value, dtype=float).ravel()
        size = value.size if size is None else size
        self.offsets[slot] = self.n
        self.sizes[slot] = size
        self.parts.append((self.n, size, value))
        self.n += size

    def build(self):
        arr = np.zeros(max(self.n, 1))
        for start, size, value in self.parts:
            if value is not None:
                arr[start:start + size] = value
        return arr


class FastDerivative:
    """Callable ``f(x, out)`` equal to ``model._derivative`` (see module doc)."""

    def __init__(self, model):
        _check_supported(model)
        self.model = model
        self._set_road()
        self._build_work()
        self.refresh_constants()

    def _set_road(self):
        self._road = self.model.road
        self.road_flat = bool(getattr(self._road, "is_flat", False))
        if hasattr(self, "W"):
            self.invalidate()

    # ------------------------------------------------------------------ layout
    def _build_work(self):
        m, L = self.model, self.model.L
        nq, nq1 = L.nq, L.nq + 1
        tr = m.tire.result
        cb = m._contact_buffers()
        if cb is None:                        # road without make_contact_buffers: its own result
            cb = m.road._res
        self._contact = cb
        # (slot, owner object, attribute or dict key, shape)
        spec = [
            (kn.W_A, m, "_A", (3, 3)), (kn.W_X, m, "_X", (4, 2)), (kn.W_XD, m, "_Xd", (4, 2)),
            (kn.W_VAL, m, "_sur_val", (4, 21)), (kn.W_D1, m, "_sur_d1", (4, 21, 2)),
            (kn.W_D2, m, "_sur_d2", (4, 21, 2, 2)),
            (kn.W_T, m, "_T", (10, 3, nq1)), (kn.W_R, m, "_R", (10, 3, nq1)),
            (kn.W_RHO, m, "_rho", (10, 3)), (kn.W_J, m, "_J", (10, 3, 3)),
            (kn.W_F, m, "_F", (10, 3)), (kn.W_N, m, "_N", (10, 3)), (kn.W_Q, m, "_Q", (nq1,)),
            (kn.W_G, m, "_G", (2, nq1)), (kn.W_GAMMA, m, "_gamma", (2,)),
            (kn.W_MG, m, "_Mg", (6, 6)), (kn.W_FG, m, "_Fg", (6,)), (kn.W_PG, m, "_Pg", (nq, 6)),
            (kn.W_QX, m, "_qx", (nq1,)), (kn.W_QDX, m, "_qdx", (nq1,)),
            (kn.W_LFZ, m.last, "fz", (4,)), (kn.W_LFX, m.last, "fx", (4,)),
            (kn.W_LFY, m.last, "fy", (4,)), (kn.W_LMZ, m.last, "mz", (4,)),
            (kn.W_LKAP, m.last, "slip_ratio", (4,)), (kn.W_LALPHA, m.last, "slip_angle", (4,)),
            (kn.W_LDRIVE, m.last, "drive", (4,)), (kn.W_LBRAKE, m.last, "brake", (4,)),
            (kn.W_LSTEER, m.last, "steer", (4,)), (kn.W_LTRAVEL, m.last, "travel", (4,)),
            (kn.W_LACC, m, "last_acc", (6,)), (kn.W_WCW, m, "last_wheel_center_world", (4, 3)),
            (kn.W_SPRF, m, "_spring_force", (4,)), (kn.W_DAMPF, m, "_damper_force", (4,)),
            (kn.W_DRIVE, m, "_drive", (4,)), (kn.W_BCAP, m, "_brake_cap", (4,)),
            (kn.W_TFZ, tr, "fz", (4,)), (kn.W_TFX, tr, "fx", (4,)), (kn.W_TFY, tr, "fy", (4,)),
            (kn.W_TMZ, tr, "mz", (4,)), (kn.W_TMY, tr, "my", (4,)),
            (kn.W_TRE, tr, "effective_rolling_radius", (4,)), (kn.W_TRL, tr, "loaded_radius", (4,)),
            (kn.W_TCL, tr, "contact_length", (4,)), (kn.W_TKAP, tr, "slip_ratio", (4,)),
            (kn.W_TALPHA, tr, "slip_angle", (4,)), (kn.W_TMU, tr, "friction", (4,)),
            (kn.W_TSD, tr, "state_derivative", (4, 2)),
            (kn.W_CP, cb, "contact_point", (4, 3)), (kn.W_CN, cb, "normal", (4, 3)),
            (kn.W_CDEFL, cb, "deflection", (4,)), (kn.W_CFWD, cb, "forward", (4, 3)),
            (kn.W_CLAT, cb, "lateral", (4, 3)), (kn.W_CINCL, cb, "inclination", (4,)),
        ]
        scratch = [(kn.W_DT, (10, 3)), (kn.W_DR, (10, 3)), (kn.W_LS, (4,)), (kn.W_UW, (4, 3)),
                   (kn.W_PT, (3,)), (kn.W_BAR, (4,)), (kn.W_HEAD, (4, 3)), (kn.W_U, (4, 3)),
                   (kn.W_RHOC, (4, 3)), (kn.W_XDXD, (4, 2, 2)), (kn.W_ACCP, (4, 3)),
                   (kn.W_ACCR, (4, 3)), (kn.W_OMB, (10, 3)), (kn.W_VELB, (10, 3)), (kn.W_TAU, (nq,)),
                   # per-kernel scratch (sizes: see the kernels' carving of S)
                   (kn.W_SSUR, (69 * m.surrogates._mono.shape[2] + 126,)), (kn.W_SKIN, (100,)),
                   (kn.W_SF, (500 + 3 * nq * nq + 30 * nq,)),
                   (kn.W_XC, (L.n + 1,))]          # state of the last full evaluation + valid flag
        pk = _Packer(kn.N_W)
        for slot, owner, key, shape in spec:
            cur = owner[key] if isinstance(owner, dict) else getattr(owner, key)
            if np.shape(cur) != shape:
                raise NotSupported(f"buffer {key} has shape {np.shape(cur)}, expected {shape}")
            pk.add(slot, cur)
        for slot, shape in scratch:
            pk.add(slot, size=int(np.prod(shape)))
        self.W = pk.build()
        self._w_offsets = pk.offsets
        self.views = {}
        for slot, owner, key, shape in spec:
            o = pk.offsets[slot]
            view = self.W[o:o + int(np.prod(shape))].reshape(shape)
            if isinstance(owner, dict):
                owner[key] = view
            else:
                setattr(owner, key, view)
        for slot, shape in scratch:
            o = pk.offsets[slot]
            self.views[slot] = self.W[o:o + int(np.prod(shape))].reshape(shape)
        self._Dt, self._Dr, self._ls = self.views[kn.W_DT], self.views[kn.W_DR], self.views[kn.W_LS]
        self._wcw, self._uw, self._pt_out = m.last_wheel_center_world, self.views[kn.W_UW], self.views[kn.W_PT]

    def invalidate(self):
        """Forget the last evaluated state (next call recomputes everything). Needed only
        if something else (e.g. the numpy ``VehicleModel._derivative``) wrote the model's
        buffers since the last call: a call at the same state reuses them."""
        self.W[self._w_offsets[kn.W_XC] + self.model.L.n] = 0.0

    def refresh_constants(self):
        """(Re-)read the model's constants into K and I."""
        m, L = self.model, self.model.L
        s, t, sf, pt = m.surrogates, m.tire, m.suspension_forces, m.powertrain
        pk = _Packer(kn.N_K)
        pk.add(kn.K_CG, m.cg)
        pk.add(kn.K_M, m._m)
        pk.add(kn.K_MCH, [m.m_chassis])
        pk.add(kn.K_JCH, m.J_chassis)
        pk.add(kn.K_JCL, m.J_carrier_local)
        pk.add(kn.K_SPINI, m.spin_inertia)
        pk.add(kn.K_PAXIS, m.pinion_axis)
        pk.add(kn.K_RACKC, m.rack_center)
        pk.add(kn.K_RACKG, [m.rack_gain])
        pk.add(kn.K_SPRU, m.spring_upper)
        pk.add(kn.K_DAMPU, m.damper_upper)
        pk.add(kn.K_TRI, m.tie_rod_inner)
        pk.add(kn.K_DDL, m.damper_design_length)
        pk.add(kn.K_TRL, m.tie_rod_length)
        pk.add(kn.K_BAUM, [m.baumgarte_alpha, m.baumgarte_beta])
        pk.add(kn.K_BST, [m.brake_stick_time])
        pk.add(kn.K_DZD, m._dz_design)
        npow = s._mono.shape[2]
        if s._mono.shape != (4, 21 * npow, npow):
            raise NotSupported(f"surrogate monomials of shape {s._mono.shape}")
        # [corner, x1 power, x0 power, channel] (kernels.surrogate_evaluate)
        pk.add(kn.K_MONO, s._mono.reshape(4, 21, npow, npow).transpose(0, 3, 2, 1))
        if not np.array_equal(s._scale[:, 1] == 0.0, ~s.has_x1):
            raise NotSupported("surrogate scale / has_x1 layout")
        pk.add(kn.K_SMID, s._mid)
        pk.add(kn.K_SSCALE, s._scale)
        pk.add(kn.K_SCLO, s._clip_lo)
        pk.add(kn.K_SCHI, s._clip_hi)
        tp = np.zeros((kn.N_TP, 4))
        rows = {kn.TP_R0: t.R0, kn.TP_HALF_R0: t._half_R0, kn.TP_TWO_R0: t._two_R0, kn.TP_KZ: t.kz,
                kn.TP_CZ: t.cz, kn.TP_DMU: t._dmu, kn.TP_MU0: t.mu0, kn.TP_KX: t.kx, kn.TP_KY: t.ky,
                kn.TP_CX: t.cx, kn.TP_CY: t.cy, kn.TP_INV_KS: t._inv_Ks, kn.TP_INV_KA: t._inv_Ka,
                kn.TP_TC_SX: t._tc_sx, kn.TP_TC_SY: t._tc_sy, kn.TP_INV_TB: t._inv_tb,
                kn.TP_NEG_CRR: t._neg_crr, kn.TP_KG: t.Kg}
        for r, v in rows.items():
            tp[r] = v
        pk.add(kn.K_TIRE, tp)
        pk.add(kn.K_H, [m.step_size])
        pk.add(kn.K_SPRATE, sf.spring_rate)
        pk.add(kn.K_FREEL, sf.free_length)
        pk.add(kn.K_STOPS, np.array([sf.bump_clearance, sf.bump_rate, sf.bump_cubic,
                                     sf.rebound_clearance, sf.rebound_rate, sf.rebound_cubic]))
        nt = max(max(tb.x.size for tb in sf.bump_tables), max(tb.x.size for tb in sf.rebound_tables))

        def padded(tables, attr):
            a = np.zeros((4, nt))
            for k, tb in enumerate(tables):
                v = getattr(tb, attr)
                a[k, :v.size] = v
                a[k, v.size:] = v[-1]
            return a
        # BTX, BTY, RTX, RTY, BSLOPE must follow each other (the kernel slices between them)
        pk.add(kn.K_BTX, padded(sf.bump_tables, "x"))
        pk.add(kn.K_BTY, padded(sf.bump_tables, "y"))
        pk.add(kn.K_RTX, padded(sf.rebound_tables, "x"))
        pk.add(kn.K_RTY, padded(sf.rebound_tables, "y"))
        pk.add(kn.K_BSLOPE, [tb.last_slope for tb in sf.bump_tables])
        pk.add(kn.K_RSLOPE, [tb.last_slope for tb in sf.rebound_tables])
        pk.add(kn.K_ARB, m.antiroll.rate)
        pk.add(kn.K_BRMAX, m.brakes.max_torque)
        st = m.steering
        pk.add(kn.K_STEER, [st.column.k, st.column.c, st.steering_wheel_lock])
        pk.add(kn.K_PTW, pt.speed_weights)
        pk.add(kn.K_PTSPLIT, pt.split)
        pk.add(kn.K_GEARS, pt.gear_ratios)
        pk.add(kn.K_PT, [pt.final_drive, pt.idle_speed, pt.stall_speed, pt.stall_torque_ratio,
                         pt.drag_torque, pt.efficiency])
        pk.add(kn.K_PTMAPX, pt.speed_map)
        pk.add(kn.K_PTMAPY, pt.torque_map)
        self.K = pk.build()
        ints = np.zeros(kn.N_I, dtype=np.int64)
        ints[kn.I_NQ] = L.nq
        ints[kn.I_SPIN0] = L.spin0
        ints[kn.I_PINION] = L.pinion
        ints[kn.I_DUMMY] = L.dummy
        ints[kn.I_STEERED] = 1 if m.n_constraints else 0
        ints[kn.I_NPOW] = npow
        ints[kn.I_NMAP] = pt.speed_map.size
        ints[kn.I_ROAD_FLAT] = 1 if self.road_flat else 0
        ints[kn.I_VAR:kn.I_VAR + 8] = L.var.ravel()
        ints[kn.I_BTN:kn.I_BTN + 4] = [tb.x.size for tb in sf.bump_tables]
        ints[kn.I_RTN:kn.I_RTN + 4] = [tb.x.size for tb in sf.rebound_tables]
        cols = -np.ones((10, 3), dtype=np.int64)
        for k in range(4):
            used = [int(i) for i in L.var[k] if i != L.dummy]
            cols[k, :len(used)] = used
            cols[4 + k, :len(used) + 1] = used + [L.spin0 + k]
        cols[8, 0] = cols[9, 0] = L.pinion
        ints[kn.I_COLS:kn.I_COLS + 30] = cols.ravel()
        self.I = np.concatenate((self._w_offsets, pk.offsets, ints)).astype(np.int64)
        self._oor = s.out_of_range
        self._R0 = t.R0
        self.invalidate()

    # ------------------------------------------------------------------ call
    def __call__(self, x, out):
        """out = x' at state x (C-contiguous float64 (n,) arrays, as the integrators pass)."""
        m = self.model
        if m.road is not self._road:                 # road swapped on a live model
            self._set_road()
        if self.road_flat:
            kn.derivative_flat(x, out, self.W, self.K, self.I, self._oor, m._inputs,
                               m.powertrain.gear_index)
        else:
            reuse = kn.same_state(x, self.W, self.I)
            if not reuse:
                kn.kinematics(x, self.W, self.K, self.I, self._oor)
                m.road.contact(self._wcw, self._uw, self._R0, self._contact)
            kn.forces_and_solve(x, out, self.W, self.K, self.I, m._inputs, m.powertrain.gear_index, reuse)
        # attributes the numpy path rebinds to fresh arrays every call
        m._D_t = self._Dt
        m._D_r = self._Dr
        m._spring_length = self._ls
        m._tire_deflection = self._contact.deflection
        m._last_rolling_radius = m.tire.result.effective_rolling_radius
        pto = self._pt_out
        if pto[2] != 0.0:
            pt = m.powertrain
            pt.engine_speed = float(pto[0])
            pt.torque_ratio = float(pto[1])


class StepTail:
    """Compiled ``_update_outputs()`` and ``_check_state(x)`` of a model driven by
    ``fast`` (a FastDerivative of the same model). Re-binds the model's ModelOutputs
    arrays to views of one flat array (values kept; do this before anyone holds them)."""

    def __init__(self, model, fast):
        if fast.model is not model:
            raise ValueError("fast derivative of another model")
        o = model.outputs
        names = {n for n, _, _ in kn.OUTPUT_LAYOUT}
        if set(o.field_names()) != names:
            raise NotSupported(f"ModelOutputs fields changed: {sorted(set(o.field_names()) ^ names)}")
        self.model, self.fast = model, fast
        self.OW = np.zeros(kn.N_OW)
        for name, off, size in kn.OUTPUT_LAYOUT:
            cur = getattr(o, name)
            if cur.size != size:
                raise NotSupported(f"ModelOutputs.{name} has size {cur.size}")
            view = self.OW[off:off + size].reshape(cur.shape)
            view[...] = cur
            setattr(o, name, view)
        self.refresh_constants()

    def refresh_constants(self):
        m = self.model
        self.OW[kn.OW_IMU:kn.OW_IMU + 3] = m.imu_offset
        self.OW[kn.OW_ORIGIN_Z] = getattr(m, "_origin_height", 0.0)

    def update_outputs(self):
        m = self.model
        self.OW[kn.OW_ORIGIN_Z] = m._origin_height         # reset() may change it
        kn.update_outputs(m._x, self.fast.W, self.fast.I, self.OW, m._inputs_eval,
                          m.step_count * m.step_size)

    def check_state(self, x) -> str:
        m = self.model
        code, value = kn.check_state(x, m.L.nq, m.surrogates.out_of_range)
        if code == 0:
            return ""
        if code == 1:
            return "non-finite state"
        if code == 2:
            return f"chassis speed {value:.1f} m/s out of range"
        if code == 3:
            return f"chassis angular velocity {value:.1f} rad/s out of range"
        if code == 4:
            return "relative velocity out of range"
        if m._far_out_of_range(x):
            return "suspension travel far outside its kinematic range"
        return ""
