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
from .layout import PARAMS, allocate, fields

_AXLE_OF_CORNER = ('front', 'front', 'rear', 'rear')
#: the suspension force elements' fields of VehicleParams (layout.py)
SUSPENSION_PARAMS = ('spring_rate', 'spring_free_length', 'bump_clearance', 'bump_rate', 'bump_cubic',
                     'rebound_clearance', 'rebound_rate', 'rebound_cubic', 'damper_bump_x', 'damper_bump_y',
                     'damper_bump_n', 'damper_bump_slope', 'damper_rebound_x', 'damper_rebound_y',
                     'damper_rebound_n', 'damper_rebound_slope', 'damper_design_length')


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
        self._records = None            # own params record (the Python methods)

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

    @property
    def table_size(self) -> int:
        """Points of the longest damper table (the padded width in the params record)."""
        return max(tb.x.size for tb in self.bump_tables + self.rebound_tables)

    def write_params(self, p) -> None:
        """The force-element fields of a params record's views (all but
        damper_design_length, which is geometry); tables padded with their last point."""
        p.spring_rate, p.spring_free_length = self.spring_rate, self.free_length
        for name in ('bump_clearance', 'bump_rate', 'bump_cubic', 'rebound_clearance', 'rebound_rate',
                     'rebound_cubic'):
            setattr(p, name, getattr(self, name))
        n = self.table_size
        for curve, tables in (('bump', self.bump_tables), ('rebound', self.rebound_tables)):
            for k, tb in enumerate(tables):
                getattr(p, f'damper_{curve}_x')[k] = np.pad(tb.x, (0, n - tb.x.size), mode='edge')
                getattr(p, f'damper_{curve}_y')[k] = np.pad(tb.y, (0, n - tb.y.size), mode='edge')
            setattr(p, f'damper_{curve}_n', [tb.x.size for tb in tables])
            setattr(p, f'damper_{curve}_slope', [tb.last_slope for tb in tables])

    def _params(self, design_length=None):
        if self._records is None:
            self._records = allocate(fields(PARAMS, SUSPENSION_PARAMS), {'ntab': self.table_size})
        P, p = self._records
        self.write_params(p)
        if design_length is not None:
            p.damper_design_length = design_length
        return P

    def spring_force(self, length, out):
        """Coil spring force (4), + pushes apart. length: seat-to-seat length, m."""
        spring_forces(self._params(), np.ascontiguousarray(length, dtype=float), out)
        return out

    def spring_energy(self, length) -> float:
        """Potential energy of the four springs, J (for energy checks)."""
        d = self.free_length - np.asarray(length)
        return float(0.5 * np.sum(self.spring_rate * d * d))

    def damper_only(self, rate, out):
        """Damper force (4) from the tables, + pushes apart. rate = d(length)/dt, m/s."""
        damper_forces(self._params(np.zeros(4)), np.zeros(4), np.ascontiguousarray(rate, dtype=float), out, 1)
        return out

    def stop_force(self, length, design_length, out):
        """Bump + rebound stop force (4), + pushes apart (progressive: rate x + cubic x^3)."""
        damper_forces(self._params(design_length), np.ascontiguousarray(length, dtype=float), np.zeros(4), out, 2)
        return out

    def damper_force(self, length, design_length, rate, out):
        """Damper + bump/rebound stops (4), + pushes apart.

        length, design_length: damper length now and at design ride height, m;
        rate: d(length)/dt, m/s."""
        damper_forces(self._params(design_length), np.ascontiguousarray(length, dtype=float),
                      np.ascontiguousarray(rate, dtype=float), out, 0)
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
        travel = np.array([dz_left[0], dz_right[0], dz_left[1], dz_right[1]], dtype=float)
        antiroll_forces(self.rate, travel, out)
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
def spring_force(p, k, length):
    """Coil spring of corner k at seat-to-seat ``length`` (m), + pushes apart, N."""
    return (p.spring_free_length[k] - length) * p.spring_rate[k]


@jit
def stop_force(p, k, length):
    """Bump + rebound stops of corner k at damper ``length`` (m), + pushes apart, N."""
    xb = (p.damper_design_length[k] - length) - p.bump_clearance[k]
    xb = max(xb, 0.0)
    f = xb * (p.bump_rate[k] + p.bump_cubic[k] * xb * xb)
    xr = (length - p.damper_design_length[k]) - p.rebound_clearance[k]
    xr = max(xr, 0.0)
    return f - xr * (p.rebound_rate[k] + p.rebound_cubic[k] * xr * xr)


@jit
def damper_table_force(p, k, rate):
    """Damper tables of corner k at length ``rate`` (m/s): +bump(-rate) in compression,
    -rebound(rate) in extension, N."""
    if rate < 0.0:
        return table(p.damper_bump_x[k], p.damper_bump_y[k], p.damper_bump_n[k], -rate, p.damper_bump_slope[k])
    return -table(p.damper_rebound_x[k], p.damper_rebound_y[k], p.damper_rebound_n[k], rate,
                  p.damper_rebound_slope[k])


@jit
def damper_force(p, k, length, rate):
    """Damper (tables) + bump and rebound stops of corner k, + pushes apart, N."""
    return stop_force(p, k, length) + damper_table_force(p, k, rate)


@jit
def antiroll_forces(rate, travel, out):
    """Anti-roll bars (AntiRollBar): wheel forces ``out`` (4) from the wheel-centre travels
    (4, FL FR RL RR) and the per-axle rates (2)."""
    d0 = rate[0] * (travel[0] - travel[1])
    d1 = rate[1] * (travel[2] - travel[3])
    out[0] = -d0
    out[1] = d0
    out[2] = -d1
    out[3] = d1


@jit
def spring_forces(P, length, out):
    """spring_force of the four corners (SuspensionForces.spring_force)."""
    for k in range(4):
        out[k] = spring_force(P[0], k, length[k])


@jit
def damper_forces(P, length, rate, out, part):
    """The four corners' damper_force (part 0), damper tables only (1) or stops only (2)."""
    for k in range(4):
        if part == 1:
            out[k] = damper_table_force(P[0], k, rate[k])
        elif part == 2:
            out[k] = stop_force(P[0], k, length[k])
        else:
            out[k] = damper_force(P[0], k, length[k], rate[k])
