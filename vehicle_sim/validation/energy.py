"""Work-energy balance of the plant where no reference solution exists (issue 12).

The work-energy theorem for the plant's multibody system: the change of kinetic plus
gravitational energy equals the work of every force element,

    d(T + V_g) = W_springs + W_dampers(+stops) + W_bars + W_tires + W_drive + W_brakes + W_column

(the tie-rod constraints do no work). Each term is computed here from the plant's own data
record (layout.py: body velocities, element lengths and forces, contact-point kinematics),
not from its equations of motion: a force element's work is the integral of its force over
its own length change (trapezoid rule), the tire's the integral of the contact force times
the velocity of the wheel's material point at the contact plus the moments times the wheel's
absolute angular velocity. An equation of motion that does not derive from these forces --
an inconsistent velocity transformation, a surrogate frozen at its fit-range boundary with
live derivatives (the position stops but the coordinate keeps its inertia), a reaction torque
on the wrong body -- leaves a residual. SI units (J, W).
"""

from __future__ import annotations

import numpy as np

from ..model.vehicle import GRAVITY

#: work terms of the balance, in report order
TERMS = ('springs', 'dampers', 'bars', 'tires', 'drive', 'brakes', 'column')


class WorkEnergyMeter:
    """Samples a VehicleModel after each step and integrates the work of its force elements.

    ``sample()`` evaluates the right-hand side at the current state (one extra evaluation:
    the data record then describes x_n itself) and accumulates the work since the last
    sample; ``result()`` gives the balance. ``inboard``: where the drive-shaft reaction acts
    (chassis for an inboard differential, carrier otherwise), from the vehicle config."""

    def __init__(self, model):
        self.model = model
        cfg = model.config
        self.inboard = cfg['powertrain']['differential'] == 'inboard'
        self._f = np.zeros(model.L.n)
        self._prev = None
        self.work = dict.fromkeys(TERMS, 0.0)
        self.abs_work = 0.0                 # sum of |increments| of every term: the energy flow
        self.start = self.last = None

    def _state(self) -> dict:
        m = self.model
        d, p, x, L = m._dv, m._pv, m._x, m.L
        m._derivative(x, self._f)
        A = d.A
        v_c, w_c = x[L.v], x[L.w]                     # chassis, its own axes
        kin = 0.5 * p.m_chassis * (v_c @ v_c) + 0.5 * w_c @ (p.J_chassis @ w_c)
        kin += 0.5 * float(np.sum(p.m_body * np.einsum('bi,bi->b', d.vel_b, d.vel_b)))
        kin += 0.5 * float(np.einsum('bi,bij,bj->', d.omega_b, d.J, d.omega_b))
        z_b = x[2] + d.rho @ A[2]
        grav = GRAVITY * (p.m_chassis * x[2] + float(p.m_body @ z_b))
        # contact: force on the tire and the velocity of the wheel's material point there
        w_wheel = d.omega_b[4:8] @ A.T                 # world
        f = d.fx[:, None] * d.forward + d.fy[:, None] * d.lateral + d.fz[:, None] * d.normal
        v_contact = d.v_wc + np.cross(w_wheel, d.arm)
        moment = d.mz[:, None] * d.normal + d.my[:, None] * d.spin_axis_world
        tire_power = float(np.sum(f * v_contact) + np.sum(moment * w_wheel))
        spin_rel = x[L.qd.start + p.spin0:L.qd.start + p.spin0 + 4]
        u = d.spin_axis                                 # chassis axes
        host = w_c[None, :] if self.inboard else d.omega_b[0:4]
        shaft_rate = np.einsum('ki,ki->k', d.omega_b[4:8] - host, u)
        drive_power = float(d.drive @ shaft_rate)
        brake_power = float(d.brake_torque @ spin_rel)       # carrier-wheel friction
        th, thd = x[L.q.start + p.pinion], x[L.qd.start + p.pinion]
        sw = float(d.inputs[0])
        sw_rate = float(d.steering_wheel_rate)
        column_power = float(-(p.column_k * (th - sw) + p.column_c * (thd - sw_rate)) * thd)
        damper_len = np.linalg.norm(d.sur_val[:, 15:18] - p.damper_upper, axis=1)
        return {'t': m.time, 'energy': kin + grav, 'kinetic': kin, 'gravity': grav,
                'spring_length': d.spring_length.copy(), 'spring_force': d.spring_force.copy(),
                'damper_length': damper_len, 'damper_force': d.damper_force.copy(),
                'travel': d.travel.copy(), 'bar_force': d.bar_force.copy(),
                'tires': tire_power, 'drive': drive_power, 'brakes': brake_power, 'column': column_power}

    def sample(self) -> None:
        s = self._state()
        a = self._prev
        if a is None:
            self.start = s
        else:
            dt = s['t'] - a['t']
            inc = {
                'springs': float(np.sum(0.5 * (a['spring_force'] + s['spring_force'])
                                        * (s['spring_length'] - a['spring_length']))),
                'dampers': float(np.sum(0.5 * (a['damper_force'] + s['damper_force'])
                                        * (s['damper_length'] - a['damper_length']))),
                'bars': float(np.sum(0.5 * (a['bar_force'] + s['bar_force']) * (s['travel'] - a['travel']))),
            }
            for k in ('tires', 'drive', 'brakes', 'column'):
                inc[k] = 0.5 * (a[k] + s[k]) * dt
            for k, v in inc.items():
                self.work[k] += v
                self.abs_work += abs(v)
        self._prev = self.last = s

    def result(self) -> dict:
        """Energy change, the works, the residual and its size relative to the energy flow."""
        d_energy = self.last['energy'] - self.start['energy']
        total = sum(self.work.values())
        residual = d_energy - total
        return {'energy_change': d_energy, 'kinetic_change': self.last['kinetic'] - self.start['kinetic'],
                'gravity_change': self.last['gravity'] - self.start['gravity'], 'work': dict(self.work),
                'residual': residual, 'energy_flow': self.abs_work,
                'residual_rel': abs(residual) / max(self.abs_work, 1e-12), 'duration': self.last['t']}
