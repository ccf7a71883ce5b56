"""Road surfaces and the rigid-disc tire contact (paper section 4: straight run over a
circular bump).

Units: m. World frame = odom: z up; the road is z = height(x, y).

Roads:
* ``FlatRoad()``: z = 0.
* ``CircularBumpRoad(start_x, width, height)``: a transverse circular-arc bump across
  the road (independent of y), chord ``width`` along x starting at ``start_x``, top
  ``height`` at x = start_x + width/2 (the paper's bumps: 0.5 m x 0.05 m and 1 m x 0.15 m).
* ``ProfileRoad``: height table from a CSV file (``ProfileRoad.from_file``):
    - 2 columns ``x,h`` (one row per x, strictly increasing; an optional header row of
      text such as ``x,h``): height independent of y, linear in x;
    - a grid: the first row is a label then the y values (``x\\y,-2.0,0.0,2.0``), each
      following row is x then the heights at those y (x and y strictly increasing):
      bilinear interpolation.
  Lines starting with ``#`` are comments. Outside the table the edge values hold.
* ``road_from_spec(spec)``: 'flat' | 'bump:start=10,width=0.5,height=0.05' |
  'profile:PATH' | a dict {'type': 'flat'|'bump'|'profile', ...same keys..., 'path': ...}
  | None (flat) | a Road instance (returned as is).

Contact (``Road.contact``): the tire is a rigid disc of radius R in the wheel plane
(normal = spin axis). The radial compression is measured along rays from the wheel
centre in the wheel plane. Flat road: exact closed form (the lowest point of a
cambered disc; deflection = R - z_c / cos(gamma)). Other roads: rays every 5 degrees
within +-70 degrees of the downward in-plane direction; each ray's road intersection
(one fixed-point refinement) gives a penetration; the deflection is the maximum
penetration (parabolically refined over the neighbouring rays, exact where the peak is
a ray), the contact direction is the penetration-weighted mean ray (so the normal
turns smoothly as the wheel climbs a bump edge, instead of jumping from the ground
to the edge) and the normal is from the contact point toward the wheel centre,
with its component along the spin axis taken from the road's own gradient (lateral
slope). A bump road uses the flat closed form while no wheel is within the bump's reach.
The contact and the surface are compiled (``road_contact``, ``road_height``,
``road_gradient`` at the end of this file); ``Road.contact``/``height``/``gradient`` run them
for tests and the validation reference. Cost in the model (4 wheels): flat ~0.05 us,
sampled ~1 us per evaluation.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .force_elements import interp
from .jit import jit, jit_inline
from .layout import DATA, N_RAYS, PARAMS, allocate, fields

_THETA_MAX = math.radians(70.0)
RAY_ANGLES = np.linspace(-_THETA_MAX, _THETA_MAX, N_RAYS)   # rad, from the downward in-plane direction


class ContactResult:
    """Outputs of Road.contact, preallocated, updated in place (world frame).

    contact_point (4,3); normal (4,3) unit road normal at the contact; deflection (4)
    radial compression (m, <= 0 airborne); forward (4,3) = wheel heading in the road
    plane (spin_axis x normal, normalised); lateral (4,3) = normal x forward (left);
    inclination (4) = camber angle, rad, + when the top of the wheel leans to its left
    (asin(-spin_axis . normal))."""

    __slots__ = ('contact_point', 'normal', 'deflection', 'forward', 'lateral', 'inclination')

    def __init__(self):
        self.contact_point = np.zeros((4, 3))
        self.normal = np.zeros((4, 3))
        self.normal[:, 2] = 1.0
        self.deflection = np.zeros(4)
        self.forward = np.zeros((4, 3))
        self.forward[:, 0] = 1.0
        self.lateral = np.zeros((4, 3))
        self.lateral[:, 1] = 1.0
        self.inclination = np.zeros(4)


class Road:
    """Base class: the contact and the surface (height, gradient) are compiled
    (``road_contact``, ``road_height``, ``road_gradient``), from the parameters ``road_params``
    gives for the subclass."""

    is_flat = False

    def __init__(self):
        self._res = ContactResult()
        self._records = None             # own params/data records and table (compiled calls)

    def make_contact_buffers(self) -> ContactResult:
        """A fresh ContactResult to pass as ``out`` (one per caller)."""
        return ContactResult()

    def spec(self) -> str:
        raise NotImplementedError

    def _compiled(self):
        if self._records is None:
            kind, values, table = road_params(self)
            (P, p), data = allocate(fields(PARAMS, ROAD_PARAMS), {}), allocate(fields(DATA, ROAD_DATA), {})
            p.road_kind = kind
            for name, value in values.items():
                setattr(p, name, value)
            p.ray_cos, p.ray_sin = np.cos(RAY_ANGLES), np.sin(RAY_ANGLES)
            self._records = (P, p), data, table
        return self._records

    def height(self, x, y):
        """Road height (m) at world (x, y) (arrays broadcast)."""
        return self._surface(x, y)[0]

    def gradient(self, x, y):
        """(dh/dx, dh/dy), arrays like x and y broadcast."""
        return self._surface(x, y)[1:]

    def _surface(self, x, y):
        (P, _), _, table = self._compiled()
        xb, yb = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        out = np.zeros((3,) + xb.shape)
        road_surface(P, table, np.ascontiguousarray(xb).ravel(), np.ascontiguousarray(yb).ravel(),
                     out.reshape(3, -1))
        return out[0], out[1], out[2]

    # -------------------------------------------------------------- contact
    def contact(self, wheel_center, spin_axis, radius, out=None) -> ContactResult:
        """Contact of four rigid discs with the road (see module doc).

        wheel_center (4,3) world m; spin_axis (4,3) unit, pointing to the wheel's left;
        radius (4,) m. Returns ``out`` (default: the road's own ContactResult)."""
        r = self._res if out is None else out
        (P, p), (D, d), table = self._compiled()
        p.tire_R0 = radius
        d.wc_world = wheel_center
        d.spin_axis_world = spin_axis
        road_contact_records(P, D, table)
        for name in ContactResult.__slots__:
            getattr(r, name)[...] = getattr(d, name)
        return r


class FlatRoad(Road):
    """z = 0 everywhere."""

    is_flat = True

    def spec(self) -> str:
        return 'flat'


class CircularBumpRoad(Road):
    """Transverse circular-arc bump: chord ``width`` (m) along x from ``start_x`` (m),
    peak ``height`` (m); flat (z = 0) elsewhere. Arc radius (w^2/4 + h^2)/(2 h)."""

    def __init__(self, start_x: float, width: float, height: float):
        super().__init__()
        start_x, width, height = float(start_x), float(width), float(height)
        if not (math.isfinite(start_x) and math.isfinite(width) and math.isfinite(height)):
            raise ValueError(f'bump parameters must be finite, got {start_x}, {width}, {height}')
        if width <= 0.0 or height <= 0.0:
            raise ValueError(f'bump width and height must be > 0, got width={width}, height={height}')
        if height > 0.5 * width:
            raise ValueError(f'bump height must be <= width/2 (a circular segment), got {height} > {width / 2}')
        self.start_x, self.width, self.bump_height = start_x, width, height
        self.arc_radius = (0.25 * width * width + height * height) / (2.0 * height)
        self.center_x = start_x + 0.5 * width
        self._zc = height - self.arc_radius          # arc centre height (<= 0)
        self._rc2 = self.arc_radius ** 2

    def spec(self) -> str:
        return f'bump:start={self.start_x!r},width={self.width!r},height={self.bump_height!r}'


class ProfileRoad(Road):
    """Height table h(x) (linear) or h(x, y) (bilinear); edge values hold outside."""

    def __init__(self, x, heights, y=None, source=None):
        super().__init__()
        self.x = np.asarray(x, dtype=float).ravel()
        self.h = np.asarray(heights, dtype=float)
        self.y = None if y is None else np.asarray(y, dtype=float).ravel()
        self.source = source
        if self.x.size < 2 or np.any(np.diff(self.x) <= 0.0):
            raise ValueError(f'road profile {source or ""}: needs >= 2 strictly increasing x values')
        if self.y is None:
            self.h = self.h.ravel()
            if self.h.shape != self.x.shape:
                raise ValueError(f'road profile {source or ""}: {self.x.size} x values but {self.h.size} heights')
        else:
            if self.y.size < 2 or np.any(np.diff(self.y) <= 0.0):
                raise ValueError(f'road profile {source or ""}: needs >= 2 strictly increasing y values')
            if self.h.shape != (self.x.size, self.y.size):
                raise ValueError(f'road profile {source or ""}: height grid {self.h.shape} does not match '
                                 f'{self.x.size} x by {self.y.size} y')
        if not (np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.h))
                and (self.y is None or np.all(np.isfinite(self.y)))):
            raise ValueError(f'road profile {source or ""}: non-finite value')

    @classmethod
    def from_file(cls, path) -> 'ProfileRoad':
        """Read a CSV profile (format in the module doc). ValueError on a bad file."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ValueError(f'road profile {path}: cannot read ({exc})') from None
        rows = [row for row in csv.reader(line for line in text.splitlines()
                                          if line.strip() and not line.lstrip().startswith('#'))]
        rows = [[c.strip() for c in row if c.strip() != ''] for row in rows]
        rows = [row for row in rows if row]
        if not rows:
            raise ValueError(f'road profile {path}: empty')

        def num(v, where):
            try:
                return float(v)
            except ValueError:
                raise ValueError(f'road profile {path}: {where}: not a number: {v!r}') from None

        first_is_header = any(not _is_number(v) for v in rows[0])
        if len(rows[0]) > 2:
            # grid: header = label (ignored) + y values
            header = rows[0]
            ys = [num(v, 'header') for v in header[1:]]
            xs, grid = [], []
            for i, row in enumerate(rows[1:], start=2):
                if len(row) != len(ys) + 1:
                    raise ValueError(f'road profile {path}: row {i}: expected {len(ys) + 1} values, got {len(row)}')
                xs.append(num(row[0], f'row {i}'))
                grid.append([num(v, f'row {i}') for v in row[1:]])
            return cls(xs, np.array(grid), y=ys, source=str(path))
        body = rows[1:] if first_is_header else rows
        xs, hs = [], []
        for i, row in enumerate(body, start=1):
            if len(row) != 2:
                raise ValueError(f'road profile {path}: row {i}: expected 2 values (x, h), got {len(row)}')
            xs.append(num(row[0], f'row {i}'))
            hs.append(num(row[1], f'row {i}'))
        return cls(xs, hs, source=str(path))

    def spec(self) -> str:
        return f'profile:{self.source}' if self.source else 'profile:<in memory>'


def _is_number(v) -> bool:
    try:
        float(v)
        return True
    except ValueError:
        return False


def _parse_kv(text, where):
    out = {}
    for part in filter(None, (p.strip() for p in text.split(','))):
        if '=' not in part:
            raise ValueError(f'road spec {where!r}: expected key=value, got {part!r}')
        k, v = part.split('=', 1)
        out[k.strip()] = v.strip()
    return out


def road_from_spec(spec) -> Road:
    """Road from a spec string, dict, None (flat) or Road (see module doc).
    ValueError with the offending text on a bad spec."""
    if spec is None:
        return FlatRoad()
    if isinstance(spec, Road):
        return spec
    if isinstance(spec, dict):
        kind = str(spec.get('type', '')).strip().lower()
        params = {k: v for k, v in spec.items() if k != 'type'}
    elif isinstance(spec, str):
        s = spec.strip()
        kind, _, rest = s.partition(':')
        kind = kind.strip().lower()
        if kind == 'profile':
            params = {'path': rest.strip()}
        else:
            params = _parse_kv(rest, spec)
    else:
        raise ValueError(f'road spec must be a string, dict or None, got {type(spec).__name__}')
    if kind == 'flat':
        if params:
            raise ValueError(f'road spec {spec!r}: flat takes no parameters')
        return FlatRoad()
    if kind == 'bump':
        allowed = {'start', 'width', 'height'}
        extra = set(params) - allowed
        if extra:
            raise ValueError(f'road spec {spec!r}: unknown bump parameter {sorted(extra)[0]!r} '
                             f'(allowed: start, width, height)')
        vals = {}
        for k, default in (('start', 10.0), ('width', 0.5), ('height', 0.05)):
            v = params.get(k, default)
            try:
                vals[k] = float(v)
            except (TypeError, ValueError):
                raise ValueError(f'road spec {spec!r}: bump {k} is not a number: {v!r}') from None
        return CircularBumpRoad(vals['start'], vals['width'], vals['height'])
    if kind == 'profile':
        path = params.get('path')
        if not path:
            raise ValueError(f'road spec {spec!r}: profile needs a path (profile:PATH)')
        return ProfileRoad.from_file(path)
    raise ValueError(f'road spec {spec!r}: unknown road type {kind!r} (flat, bump, profile)')


# ------------------------------------------------------------------------- compiled contact
ROAD_FLAT, ROAD_BUMP, ROAD_PROFILE_X, ROAD_PROFILE_XY = 0, 1, 2, 3
#: the road's fields of VehicleParams / VehicleData (layout.py); tire_R0 = the wheel radii
ROAD_PARAMS = ("road_kind", "bump_center_x", "bump_width", "bump_zc", "bump_rc2", "profile_nx",
               "profile_ny", "ray_cos", "ray_sin", "tire_R0")
ROAD_DATA = ("wc_world", "spin_axis_world", "contact_point", "normal", "deflection", "forward", "lateral",
             "inclination", "tmp")


def road_params(road):
    """(road_kind, {bump field: value}, road_table) of ``road`` for VehicleParams: the
    profile's table is [x, h] (h(x)) or [x, y, h row-major] (h(x, y))."""
    empty = np.zeros(1)
    if isinstance(road, FlatRoad):
        return ROAD_FLAT, {}, empty
    if isinstance(road, CircularBumpRoad):
        return ROAD_BUMP, {"bump_center_x": road.center_x, "bump_width": road.width,
                           "bump_zc": road._zc, "bump_rc2": road._rc2}, empty
    if isinstance(road, ProfileRoad):
        if road.y is None:
            return ROAD_PROFILE_X, {"profile_nx": road.x.size, "profile_ny": 0}, \
                np.concatenate((road.x, road.h))
        return ROAD_PROFILE_XY, {"profile_nx": road.x.size, "profile_ny": road.y.size}, \
            np.concatenate((road.x, road.y, road.h.ravel()))
    raise ValueError(f"road type {type(road).__name__} has no compiled contact "
                     "(FlatRoad, CircularBumpRoad, ProfileRoad)")


@jit
def _cell(grid, n, v):
    """(i, t, inside) of v in the strictly increasing grid[:n] (ProfileRoad._locate)."""
    lo = 0
    hi = n
    while lo < hi:                           # searchsorted(grid, v, 'right')
        mid = (lo + hi) // 2
        if v < grid[mid]:
            hi = mid
        else:
            lo = mid + 1
    i = min(max(lo - 1, 0), n - 2)
    t = (v - grid[i]) / (grid[i + 1] - grid[i])
    return i, min(max(t, 0.0), 1.0), (v >= grid[0]) and (v <= grid[n - 1])


@jit
def road_height(p, table, x, y):
    """Road height at world (x, y), m."""
    kind = p.road_kind
    if kind == ROAD_BUMP:
        # the arc is >= 0 exactly on the chord: clipping at 0 gives the flat road outside
        dx = x - p.bump_center_x
        return max(math.sqrt(max(p.bump_rc2 - dx * dx, 0.0)) + p.bump_zc, 0.0)
    nx = p.profile_nx
    xs = table[:nx]
    if kind == ROAD_PROFILE_X:
        return interp(x, xs, table[nx:2 * nx], nx)
    if kind == ROAD_PROFILE_XY:
        ny = p.profile_ny
        ys = table[nx:nx + ny]
        hg = table[nx + ny:nx + ny + nx * ny].reshape((nx, ny))
        i, tx, _ = _cell(xs, nx, x)
        j, ty, _ = _cell(ys, ny, y)
        return ((1 - tx) * (1 - ty) * hg[i, j] + tx * (1 - ty) * hg[i + 1, j]
                + (1 - tx) * ty * hg[i, j + 1] + tx * ty * hg[i + 1, j + 1])
    return 0.0


@jit
def road_gradient(p, table, x, y):
    """(dh/dx, dh/dy) of the road at world (x, y)."""
    kind = p.road_kind
    if kind == ROAD_BUMP:
        dx = x - p.bump_center_x
        root = math.sqrt(max(p.bump_rc2 - dx * dx, 1e-12))
        return -dx / root * (1.0 if abs(dx) < 0.5 * p.bump_width else 0.0), 0.0
    nx = p.profile_nx
    xs = table[:nx]
    if kind == ROAD_PROFILE_X:
        hs = table[nx:2 * nx]
        i, _, inside = _cell(xs, nx, x)
        return (hs[i + 1] - hs[i]) / (xs[i + 1] - xs[i]) if inside else 0.0, 0.0
    if kind == ROAD_PROFILE_XY:
        ny = p.profile_ny
        ys = table[nx:nx + ny]
        hg = table[nx + ny:nx + ny + nx * ny].reshape((nx, ny))
        i, tx, inx = _cell(xs, nx, x)
        j, ty, iny = _cell(ys, ny, y)
        gx = ((1 - ty) * (hg[i + 1, j] - hg[i, j]) + ty * (hg[i + 1, j + 1] - hg[i, j + 1])) / (xs[i + 1] - xs[i])
        gy = ((1 - tx) * (hg[i, j + 1] - hg[i, j]) + tx * (hg[i + 1, j + 1] - hg[i + 1, j])) / (ys[j + 1] - ys[j])
        return gx if inx else 0.0, gy if iny else 0.0
    return 0.0, 0.0


@jit
def flat_contact(p, d, k):
    """Closed form for z = 0 (Road.contact's flat branch), wheel k."""
    c, a = d.wc_world, d.spin_axis_world
    ax = a[k, 0]
    ay = a[k, 1]
    az = a[k, 2]
    cg = math.sqrt(max(1.0 - az * az, 1e-12))
    dist = c[k, 2] / cg
    d.deflection[k] = p.tire_R0[k] - dist
    kk = dist * az / cg
    d.contact_point[k, 0] = c[k, 0] + kk * ax
    d.contact_point[k, 1] = c[k, 1] + kk * ay
    d.contact_point[k, 2] = 0.0
    d.normal[k, 0] = 0.0
    d.normal[k, 1] = 0.0
    d.normal[k, 2] = 1.0
    d.forward[k, 0] = ay / cg
    d.forward[k, 1] = -ax / cg
    d.forward[k, 2] = 0.0
    d.lateral[k, 0] = ax / cg
    d.lateral[k, 1] = ay / cg
    d.lateral[k, 2] = 0.0
    d.inclination[k] = math.asin(-az)


@jit_inline
def sampled_penetration(p, d, table, k, rays):
    """Rays of wheel k (module doc) written into ``rays`` (5, N_RAYS): rows e_x, e_y, e_z
    (directions), the penetrations, -1/e_z; returns the index of the first deepest ray.
    ``rays`` is sampled_contact's local array, not a field of D: the compiler then knows the
    loops' stores do not touch what they read (D is one buffer) and vectorises them (inlined
    into sampled_contact, so that it stays local; one for the four wheels). The ray count is the compile-time
    N_RAYS (fixed trip counts), and the deepest ray is tracked in a register, not re-read
    from the array (that store-to-load chain cost ~0.1 us a wheel)."""
    c, a = d.wc_world, d.spin_axis_world
    rg = 1.0 / math.sqrt(max(1.0 - a[k, 2] * a[k, 2], 1e-12))
    d0 = a[k, 2] * a[k, 0] * rg               # down in the wheel plane
    d1 = a[k, 2] * a[k, 1] * rg
    d2 = (a[k, 2] * a[k, 2] - 1.0) * rg
    f0 = d1 * a[k, 2] - d2 * a[k, 1]          # d x a: forward in the wheel plane
    f1 = d2 * a[k, 0] - d0 * a[k, 2]
    f2 = d0 * a[k, 1] - d1 * a[k, 0]
    R = p.tire_R0[k]
    ns = N_RAYS
    e0, e1, e2, dist, down = rays[0], rays[1], rays[2], rays[3], rays[4]
    cs, sn = p.ray_cos, p.ray_sin
    for j in range(ns):
        e0[j] = d0 * cs[j] + f0 * sn[j]
        e1[j] = d1 * cs[j] + f1 * sn[j]
        e2[j] = min(d2 * cs[j] + f2 * sn[j], -1e-6)
        down[j] = -1.0 / e2[j]                  # length per metre of height, both passes
        dist[j] = R
    cx, cy, cz = c[k, 0], c[k, 1], c[k, 2]
    for _ in range(2):                        # rim point, then one refinement at the hit
        if p.road_kind == ROAD_BUMP:          # inline, so that the rays vectorise
            bx, rc2, zc = p.bump_center_x, p.bump_rc2, p.bump_zc
            for j in range(ns):
                dx = (cx + dist[j] * e0[j]) - bx
                h = max(math.sqrt(max(rc2 - dx * dx, 0.0)) + zc, 0.0)
                dist[j] = (cz - h) * down[j]
        else:
            for j in range(ns):
                h = road_height(p, table, cx + dist[j] * e0[j], cy + dist[j] * e1[j])
                dist[j] = (cz - h) * down[j]
    pen = dist
    for j in range(ns):
        pen[j] = R - dist[j]
    best = 0                                  # the first deepest ray (NaN never wins)
    deepest = pen[0]
    for j in range(1, ns):
        if pen[j] > deepest:
            best = j
            deepest = pen[j]
    return best


# Rows of sampled_contact's per-wheel table (wheels in its columns): each stage after the
# rays is one loop over the four wheels on local rows, which the compiler runs four wide
# (the square roots and divisions of the contact frame of all wheels at once).
_DEFL, _EB, _CP, _GRAD, _NORMAL, _FWD, _LAT, _SIN, _AXIS = 0, 1, 4, 7, 9, 12, 15, 18, 19
_ROWS = 22


@jit_inline
def _deepest_direction(p, d, table, k, rays, q):
    """Wheel k's deflection (the deepest penetration, parabolically refined over the
    neighbouring rays) and the penetration-weighted mean ray (not yet normalised) into
    column k of q."""
    ns = N_RAYS
    j = sampled_penetration(p, d, table, k, rays)
    e0, e1, e2, pen = rays[0], rays[1], rays[2], rays[3]
    jm = min(max(j, 1), ns - 2)
    p0 = pen[jm - 1]
    p1 = pen[jm]
    p2 = pen[jm + 1]
    dp = p0 - p2
    curv = p0 + p2 - 2.0 * p1
    off = min(max(0.5 * dp / min(curv, -1e-15), -0.5), 0.5) * (1.0 if curv < -1e-15 else 0.0)
    defl = max(p1 - 0.25 * dp * off, pen[j])     # refined peak >= deepest ray
    s0 = 0.0                                    # three sums in one pass (independent chains)
    s1 = 0.0
    s2 = 0.0
    for jj in range(ns):
        w = max(pen[jj], 0.0)
        s0 += e0[jj] * w
        s1 += e1[jj] * w
        s2 += e2[jj] * w
    q[_DEFL, k] = defl
    q[_EB, k] = s0 if defl > 0.0 else e0[j]
    q[_EB + 1, k] = s1 if defl > 0.0 else e1[j]
    q[_EB + 2, k] = s2 if defl > 0.0 else e2[j]


@jit_inline
def _contact_frames(q):
    """Normal, forward, lateral and sin(inclination) of the four wheels from the contact
    direction q[_EB] (unit), the spin axis q[_AXIS] and the road gradient q[_GRAD] at the
    contact point: the normal's in-plane part from the envelope, its spin-axis part from the
    road slope. Reads and writes q only: one loop four wide."""
    for k in range(4):
        a0, a1, a2 = q[_AXIS, k], q[_AXIS + 1, k], q[_AXIS + 2, k]
        gx, gy = q[_GRAD, k], q[_GRAD + 1, k]
        inv = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
        na = (a2 - gx * a0 - gy * a1) * inv
        perp = math.sqrt(max(1.0 - na * na, 0.0))
        n0 = a0 * na - q[_EB, k] * perp
        n1 = a1 * na - q[_EB + 1, k] * perp
        n2 = a2 * na - q[_EB + 2, k] * perp
        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        lat = abs(n0 * a0 + n1 * a1 + n2 * a2) / max(nn, 1e-300)
        if q[_DEFL, k] <= 0.0 or lat > 0.95 or not (math.isfinite(n0) and math.isfinite(n1)
                                                     and math.isfinite(n2)):
            n0 = -gx * inv                      # airborne / grazing: the road's own normal
            n1 = -gy * inv
            n2 = inv
        r = 1.0 / max(math.sqrt(n0 * n0 + n1 * n1 + n2 * n2), 1e-300)
        n0 *= r
        n1 *= r
        n2 *= r
        f0 = a1 * n2 - a2 * n1
        f1 = a2 * n0 - a0 * n2
        f2 = a0 * n1 - a1 * n0
        r = 1.0 / max(math.sqrt(f0 * f0 + f1 * f1 + f2 * f2), 1e-300)
        f0 *= r
        f1 *= r
        f2 *= r
        q[_NORMAL, k], q[_NORMAL + 1, k], q[_NORMAL + 2, k] = n0, n1, n2
        q[_FWD, k], q[_FWD + 1, k], q[_FWD + 2, k] = f0, f1, f2
        q[_LAT, k] = n1 * f2 - n2 * f1
        q[_LAT + 1, k] = n2 * f0 - n0 * f2
        q[_LAT + 2, k] = n0 * f1 - n1 * f0
        s = -(a0 * n0 + a1 * n1 + a2 * n2)
        q[_SIN, k] = min(max(s, -1.0), 1.0)


@jit
def sampled_contact(p, d, table):
    """Rigid-disc contact of the four wheels with a non-flat road (module doc)."""
    rays = np.empty((5, N_RAYS))      # e_x, e_y, e_z, length -> penetration, -1/e_z
    q = np.empty((_ROWS, 4))
    for k in range(4):
        _deepest_direction(p, d, table, k, rays, q)
        for i in range(3):
            q[_AXIS + i, k] = d.spin_axis_world[k, i]
    wc = d.wc_world
    for k in range(4):
        b0, b1, b2 = q[_EB, k], q[_EB + 1, k], q[_EB + 2, k]
        rn = 1.0 / max(math.sqrt(b0 * b0 + b1 * b1 + b2 * b2), 1e-300)
        b0 *= rn
        b1 *= rn
        b2 *= rn
        q[_EB, k], q[_EB + 1, k], q[_EB + 2, k] = b0, b1, b2
        r = p.tire_R0[k] - q[_DEFL, k]
        q[_CP, k] = b0 * r + wc[k, 0]
        q[_CP + 1, k] = b1 * r + wc[k, 1]
        q[_CP + 2, k] = b2 * r + wc[k, 2]
    for k in range(4):
        q[_GRAD, k], q[_GRAD + 1, k] = road_gradient(p, table, q[_CP, k], q[_CP + 1, k])
    _contact_frames(q)
    for k in range(4):
        d.deflection[k] = q[_DEFL, k]
        d.inclination[k] = math.asin(q[_SIN, k])
        for i in range(3):
            d.contact_point[k, i] = q[_CP + i, k]
            d.normal[k, i] = q[_NORMAL + i, k]
            d.forward[k, i] = q[_FWD + i, k]
            d.lateral[k, i] = q[_LAT + i, k]


@jit
def road_contact(p, d, table):
    """Contact of the four wheels (d.wc_world, d.spin_axis_world, radius p.tire_R0) with
    the road: d.contact_point, normal, deflection, forward, lateral, inclination. A bump
    road takes the flat closed form while no wheel is within the bump's reach."""
    flat = p.road_kind == ROAD_FLAT
    if p.road_kind == ROAD_BUMP:
        flat = True
        for k in range(4):
            if not abs(d.wc_world[k, 0] - p.bump_center_x) > 0.5 * p.bump_width + p.tire_R0[k]:
                flat = False
    if flat:
        for k in range(4):
            flat_contact(p, d, k)
        return
    sampled_contact(p, d, table)



@jit
def road_contact_records(P, D, table):
    """road_contact on the first records of P and D (Road.contact)."""
    road_contact(P[0], D[0], table)


@jit
def road_surface(P, table, x, y, out):
    """out[0] = height, out[1:3] = gradient at the points (x, y) (Road.height, .gradient)."""
    for i in range(x.size):
        out[0, i] = road_height(P[0], table, x[i], y[i])
        out[1, i], out[2, i] = road_gradient(P[0], table, x[i], y[i])
