"""Suspension force elements: coil spring, damper (force-velocity tables), bump and
rebound stops, anti-roll bar, generic rotational spring-damper (paper section 2.3,
"translational / rotational spring damper elements, stabilizer").

Units: m, m/s, N, N m, rad. Arrays are per corner in the order FL, FR, RL, RR.
Sign convention for the translational elements: the force acts along the element
axis and is + when it pushes the two attachment points APART (a compressed spring
gives + force). Length rate = d(length)/dt: < 0 in compression (bump), > 0 in
extension (rebound).

Every per-step method takes an ``out`` array (filled and returned) and allocates
nothing beyond numpy's small temporaries.
"""

from __future__ import annotations

import numpy as np

from .jit import jit

_AXLE_OF_CORNER = ('front', 'front', 'rear', 'rear')


def axle_section(cfg: dict, axle: str, *keys):
    """cfg['axles'][axle][k0][k1]... with a clear error naming the missing key path."""
    node = cfg['axles'][axle] if 'axles' in cfg else None
    path = f'axles.{axle}'
    if node is None:
        raise KeyError('vehicle config has no "axles" section')
    for k in keys:
        if not isinstance(node, dict) or k not in node:
            raise KeyError(f'vehicle config is missing {path}.{k}')
        node = node[k]
        path = f'{path}.{k}'
    return node


def per_corner(cfg: dict, *keys, default=None) -> np.ndarray:
    """Float array (4,) [front, front, rear, rear] of axles.<axle>.<keys...>.

    ``default`` (if not None) is used where the key is absent (optional parameters that
    the schema does not list yet)."""
    vals = []
    for axle in ('front', 'rear'):
        try:
            v = axle_section(cfg, axle, *keys)
        except KeyError:
            if default is None:
                raise
            v = default
        if v is None:
            if default is None:
                raise KeyError(f'vehicle config: axles.{axle}.{".".join(keys)} is None')
            v = default
        vals.append(float(v))
    return np.array([vals[0], vals[0], vals[1], vals[1]])


class PiecewiseLinear:
    """y(x) through given points for x >= 0, extrapolated with the last segment's slope.

    Used for the damper force-speed tables. A table that does not start at x = 0 is
    completed with (0, 0) so the damper force vanishes at zero speed."""

    def __init__(self, x, y):
        x = np.asarray(x, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        if x.size != y.size or x.size < 1:
            raise ValueError(f'table needs as many forces as speeds (got {x.size} and {y.size})')
        if np.any(np.diff(x) <= 0.0) or x[0] < 0.0:
            raise ValueError('table speeds must be >= 0 and strictly increasing')
        if x[0] > 0.0:
            x = np.concatenate(([0.0], x))
            y = np.concatenate(([0.0], y))
        if x.size == 1:      # single point at 0: constant
            x = np.array([0.0, 1.0])
            y = np.array([y[0], y[0]])
        self.x = x
        self.y = y
        self.last_slope = (y[-1] - y[-2]) / (x[-1] - x[-2])

    def __call__(self, v: float) -> float:
        """Value at v >= 0 (scalar)."""
        if v > self.x[-1]:
            return float(self.y[-1] + self.last_slope * (v - self.x[-1]))
        return float(np.interp(v, self.x, self.y))


class SuspensionForces:
    """Coil springs, dampers and bump/rebound stops of the four corners.

    spring: force = rate * (free_length - length)          (+ = pushes apart)
    damper: force = +bump(-rate) in compression, -rebound(rate) in extension
            (tables in docs/CONFIG.md: forces resisting the motion, given for
            positive speeds), so force * rate <= 0 always (dissipative).
    bump stop: engages after ``clearance`` of compression of the damper from its
            design length: x = (design - length) - clearance > 0,
            force = +(rate x + cubic_rate x^3).
    rebound stop: x = (length - design) - clearance > 0, force = -(rate x + cubic_rate x^3).
    """

    def __init__(self, spring_rate, free_length, bump_tables, rebound_tables,
                 bump_clearance, bump_rate, bump_cubic, rebound_clearance, rebound_rate,
                 rebound_cubic):
        self.spring_rate = np.asarray(spring_rate, dtype=float).copy()
        self.free_length = np.asarray(free_length, dtype=float).copy()
        self.bump_tables = list(bump_tables)
        self.rebound_tables = list(rebound_tables)
        self.bump_clearance = np.asarray(bump_clearance, dtype=float).copy()
        self.bump_rate = np.asarray(bump_rate, dtype=float).copy()
        self.bump_cubic = np.asarray(bump_cubic, dtype=float).copy()
        self.rebound_clearance = np.asarray(rebound_clearance, dtype=float).copy()
        self.rebound_rate = np.asarray(rebound_rate, dtype=float).copy()
        self.rebound_cubic = np.asarray(rebound_cubic, dtype=float).copy()
        self._x = np.zeros(4)

    @classmethod
    def from_config(cls, cfg: dict) -> 'SuspensionForces':
        sus = ('suspension',)
        tables = {}
        for curve in ('bump', 'rebound'):
            per_axle = {}
            for axle in ('front', 'rear'):
                c = axle_section(cfg, axle, *sus, 'damper', curve)
                per_axle[axle] = PiecewiseLinear(c['velocities'], c['forces'])
            tables[curve] = [per_axle[a] for a in _AXLE_OF_CORNER]
        return cls(
            spring_rate=per_corner(cfg, *sus, 'spring', 'rate'),
            free_length=per_corner(cfg, *sus, 'spring', 'free_length'),
            bump_tables=tables['bump'], rebound_tables=tables['rebound'],
            bump_clearance=per_corner(cfg, *sus, 'bump_stop', 'clearance'),
            bump_rate=per_corner(cfg, *sus, 'bump_stop', 'rate'),
            bump_cubic=per_corner(cfg, *sus, 'bump_stop', 'cubic_rate', default=0.0),
            rebound_clearance=per_corner(cfg, *sus, 'rebound_stop', 'clearance'),
            rebound_rate=per_corner(cfg, *sus, 'rebound_stop', 'rate'),
            rebound_cubic=per_corner(cfg, *sus, 'rebound_stop', 'cubic_rate', default=0.0),
        )

    def spring_force(self, length, out):
        """Coil spring force (4), + pushes apart. length: seat-to-seat length, m."""
        np.subtract(self.free_length, length, out=out)
        out *= self.spring_rate
        return out

    def spring_energy(self, length) -> float:
        """Potential energy of the four springs, J (for energy checks)."""
        d = self.free_length - np.asarray(length)
        return float(0.5 * np.sum(self.spring_rate * d * d))

    def damper_only(self, rate, out):
        """Damper force (4) from the tables, + pushes apart. rate = d(length)/dt, m/s."""
        for i in range(4):
            r = float(rate[i])
            if r < 0.0:
                out[i] = self.bump_tables[i](-r)
            else:
                out[i] = -self.rebound_tables[i](r)
        return out

    def stop_force(self, length, design_length, out):
        """Bump + rebound stop force (4), + pushes apart (progressive: rate x + cubic x^3)."""
        x = self._x
        # bump stop: compression beyond the clearance
        np.subtract(design_length, length, out=x)
        x -= self.bump_clearance
        np.maximum(x, 0.0, out=x)
        out[:] = x * (self.bump_rate + self.bump_cubic * x * x)
        # rebound stop: extension beyond the clearance
        np.subtract(length, design_length, out=x)
        x -= self.rebound_clearance
        np.maximum(x, 0.0, out=x)
        out -= x * (self.rebound_rate + self.rebound_cubic * x * x)
        return out

    def damper_force(self, length, design_length, rate, out):
        """Damper + bump/rebound stops (4), + pushes apart.

        length, design_length: damper length now and at design ride height, m;
        rate: d(length)/dt, m/s."""
        self.stop_force(length, design_length, out)
        for i in range(4):
            r = float(rate[i])
            if r < 0.0:
                out[i] += self.bump_tables[i](-r)
            else:
                out[i] -= self.rebound_tables[i](r)
        return out


class AntiRollBar:
    """Anti-roll (stabilizer) bar per axle, acting at the wheels.

    rate k (N/m): force per metre of vertical travel difference between the left and
    right wheel centres. With d = dz_left - dz_right (travel, + = bump):
    force on the left wheel = -k d, on the right wheel = +k d (+ = pushes the wheel
    in the bump direction, i.e. up relative to the body); the body takes the reaction.
    These are the generalised forces on the travel coordinates when the travel is the
    wheel-centre vertical displacement."""

    def __init__(self, front_rate: float, rear_rate: float):
        self.rate = np.array([float(front_rate), float(rear_rate)])
        if np.any(self.rate < 0.0) or not np.all(np.isfinite(self.rate)):
            raise ValueError(f'anti-roll bar rates must be finite and >= 0, got {self.rate}')
        self._out = np.zeros(4)

    @classmethod
    def from_config(cls, cfg: dict) -> 'AntiRollBar':
        rates = per_corner(cfg, 'suspension', 'antiroll_bar', 'rate', default=0.0)
        return cls(rates[0], rates[2])

    def forces(self, dz_left, dz_right, out=None):
        """Wheel forces for travels dz_left, dz_right = [front, rear] (m).

        Returns (left, right): views (2,) = [front, rear] into ``out`` (4,) which holds
        FL, FR, RL, RR (default: an internal buffer)."""
        out = self._out if out is None else out
        d0 = self.rate[0] * (dz_left[0] - dz_right[0])
        d1 = self.rate[1] * (dz_left[1] - dz_right[1])
        out[0] = -d0
        out[1] = d0
        out[2] = -d1
        out[3] = d1
        return out[0::2], out[1::2]

    def energy(self, dz_left, dz_right) -> float:
        d = np.asarray(dz_left, dtype=float) - np.asarray(dz_right, dtype=float)
        return float(0.5 * np.sum(self.rate * d * d))


class RotationalSpringDamper:
    """Torsional spring-damper between two shafts (torsion bar, steering column).

    torque(dtheta, domega) = -(k dtheta + c domega) is the torque on shaft B when
    dtheta = theta_B - theta_A, domega = omega_B - omega_A (shaft A gets the opposite)."""

    def __init__(self, k: float, c: float):
        if not (np.isfinite(k) and np.isfinite(c)) or k < 0.0 or c < 0.0:
            raise ValueError(f'rotational spring-damper needs k >= 0, c >= 0, got {k}, {c}')
        self.k = float(k)
        self.c = float(c)

    def torque(self, dtheta, domega):
        return -(self.k * dtheta + self.c * domega)


# ------------------------------------------------------------------------- compiled
@jit
def interp(v, xs, ys, n):
    """numpy.interp(v, xs[:n], ys[:n]) for a scalar (numpy's formula, edge values hold)."""
    if v >= xs[n - 1]:
        return ys[n - 1]
    if not v >= xs[0]:
        return ys[0] if v < xs[0] else v      # NaN in, NaN out
    lo = 0
    hi = n - 1
    while hi - lo > 1:                      # xs[lo] <= v < xs[hi]
        mid = (lo + hi) // 2
        if xs[mid] <= v:
            lo = mid
        else:
            hi = mid
    if xs[lo] == v:
        return ys[lo]
    slope = (ys[lo + 1] - ys[lo]) / (xs[lo + 1] - xs[lo])
    return slope * (v - xs[lo]) + ys[lo]


@jit
def table(xs, ys, n, v, slope):
    """PiecewiseLinear.__call__ on a padded table row (first n points)."""
    if v > xs[n - 1]:
        return ys[n - 1] + slope * (v - xs[n - 1])
    return interp(v, xs, ys, n)


@jit
def damper_force(p, k, length, rate):
    """Damper (tables) + bump and rebound stops of corner k at damper ``length`` (m) and
    length ``rate`` (m/s), + pushes apart (SuspensionForces.damper_force)."""
    xb = (p.damper_design_length[k] - length) - p.bump_clearance[k]
    xb = max(xb, 0.0)
    f = xb * (p.bump_rate[k] + p.bump_cubic[k] * xb * xb)
    xr = (length - p.damper_design_length[k]) - p.rebound_clearance[k]
    xr = max(xr, 0.0)
    f -= xr * (p.rebound_rate[k] + p.rebound_cubic[k] * xr * xr)
    if rate < 0.0:
        f += table(p.damper_bump_x[k], p.damper_bump_y[k], p.damper_bump_n[k], -rate, p.damper_bump_slope[k])
    else:
        f -= table(p.damper_rebound_x[k], p.damper_rebound_y[k], p.damper_rebound_n[k], rate,
                   p.damper_rebound_slope[k])
    return f
