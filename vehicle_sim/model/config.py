"""Vehicle configuration: load, validate and default-fill a vehicle YAML (docs/CONFIG.md).

``load_vehicle_config(name_or_path)`` returns a plain nested dict; any problem raises
``VehicleConfigError`` whose message starts with the key path, e.g.
``axles.front.suspension.spring.rate: must be > 0, got -3.0``.  The schema is the single
table ``SCHEMA`` below (key -> Field(kind, check, default, doc)); suspension hardpoint names
come from the suspension registry (each type declares its ``required_hardpoints``).
Units: SI (m, kg, s, rad, N, N m), engine speeds in rpm.
"""
import math
import os
import re
from pathlib import Path

import numpy as np
import yaml

REQUIRED = object()   # Field default meaning "must be given"
MAX_FILE_BYTES = 1 << 20   # a vehicle file larger than this is refused unread


class _PythonLoader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats such as ``5.0e6`` and ``1e-3`` (PyYAML's
    YAML 1.1 resolver would make them strings)."""


class _Loader(getattr(yaml, 'CSafeLoader', _PythonLoader)):
    """_PythonLoader's document with libyaml's parser where PyYAML has it (~60 ms less of
    every start-up); a file it refuses is parsed again by _PythonLoader for the error's
    wording ("expected ',' or ']', but got ...")."""


for _loader in {_PythonLoader, _Loader}:
    _loader.add_implicit_resolver(
        'tag:yaml.org,2002:float',
        re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                    |\.[0-9_]+(?:[eE][-+][0-9]+)?
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$''', re.X),
        list('-+0123456789.'))


class VehicleConfigError(ValueError):
    """Bad vehicle configuration; the message starts with the key path (or file:line)."""

    def __init__(self, path, reason):
        self.key_path = path
        self.reason = reason
        super().__init__(f'{path}: {reason}')

    def __reduce__(self):          # picklable (batch replay runs in worker processes)
        return (type(self), (self.key_path, self.reason))


class Field:
    """One leaf of the schema.

    kind: 'float' | 'bool' | 'str' | 'vec3' | 'floats' (list of numbers) |
          'enum' (str, values in ``choices``) | 'hardpoints' (dict name -> vec3, per type)
    check: optional callable(value) -> error text or None (after type conversion)
    default: REQUIRED, None (optional, left None) or a value (filled when absent)
    length: fixed list length for 'floats', or None
    """
    __slots__ = ('kind', 'check', 'default', 'doc', 'length', 'choices')

    def __init__(self, kind, check=None, default=REQUIRED, doc='', length=None, choices=None):
        self.kind, self.check, self.default, self.doc = kind, check, default, doc
        self.length, self.choices = length, choices


class Section(dict):
    """A mapping of key -> Field | Section.  ``optional``: the whole section may be absent
    (then every field takes its default)."""

    def __init__(self, fields, optional=False, doc=''):
        super().__init__(fields)
        self.optional = optional
        self.doc = doc


# ---------------------------------------------------------------------------- checks
def _fmt(v):
    return repr(v) if not isinstance(v, float) else f'{v!r}'


def positive(v):
    return None if v > 0 else f'must be > 0, got {_fmt(v)}'


def nonneg(v):
    return None if v >= 0 else f'must be >= 0, got {_fmt(v)}'


def in_range(lo, hi):
    def check(v):
        return None if lo <= v <= hi else f'must be in [{lo}, {hi}], got {_fmt(v)}'
    return check


def all_of(*checks):
    def check(v):
        for c in checks:
            msg = c(v)
            if msg:
                return msg
        return None
    return check


def each(check_one):
    def check(v):
        for i, x in enumerate(v):
            msg = check_one(x)
            if msg:
                return f'element {i}: {msg}'
        return None
    return check


def increasing(v):
    for i in range(1, len(v)):
        if not v[i] > v[i - 1]:
            return f'must be strictly increasing, but element {i} ({v[i]!r}) <= element {i - 1} ({v[i - 1]!r})'
    return None


def min_len(n):
    def check(v):
        return None if len(v) >= n else f'needs at least {n} values, got {len(v)}'
    return check


def starts_at_zero(v):
    return None if v and v[0] == 0.0 else f'must start at 0, got {v[0] if v else "nothing"}'


def interval(v):
    return None if v[0] < 0.0 < v[1] else f'must be [lo, hi] with lo < 0 < hi, got {list(v)}'


# ---------------------------------------------------------------------------- schema
def _inertia(doc, products=True):
    fields = {'ixx': Field('float', positive, doc=f'{doc}, kg m^2'),
              'iyy': Field('float', positive, doc=f'{doc}, kg m^2'),
              'izz': Field('float', positive, doc=f'{doc}, kg m^2')}
    if products:
        fields.update({k: Field('float', default=0.0, doc='product of inertia, kg m^2')
                       for k in ('ixy', 'ixz', 'iyz')})
    return Section(fields)


def _damper_curve(doc):
    return Section({
        'velocities': Field('floats', all_of(min_len(2), starts_at_zero, each(nonneg), increasing),
                            doc=f'{doc} speed breakpoints, m/s, from 0, strictly increasing'),
        'forces': Field('floats', all_of(each(nonneg), increasing),
                        doc='damper force at each speed (resisting), N, strictly increasing'),
    })


_SUSPENSION = Section({
    'type': Field('enum', doc='suspension type (registry in vehicle_sim.model.suspension)'),
    'hardpoints': Field('hardpoints', doc='LEFT-side hardpoints, design frame, m; names per type'),
    'travel_range': Field('floats', interval, length=2,
                          doc='x0 fit range: wheel travel (independent) or axle bounce (solid), m, bump +'),
    'steer_range': Field('floats', interval, default=[-0.7, 0.7], length=2,
                         doc='x1 fit range of steered types (macpherson, double_wishbone), rad'),
    'roll_range': Field('floats', interval, default=[-0.2, 0.2], length=2,
                        doc='x1 fit range of solid_axle: axle roll, rad, + = left wheel up'),
    'static_toe': Field('float', in_range(-0.05, 0.05), default=0.0,
                        doc='static toe per wheel, rad, + = toe-in (front of wheel towards centre line)'),
    'static_camber': Field('float', in_range(-0.1, 0.1), default=0.0,
                           doc='static camber, rad, - = top of wheel towards centre line'),
    'spring': Section({
        'rate': Field('float', positive, doc='coil spring rate along its axis, N/m'),
        'free_length': Field('float', positive, doc='unloaded length (seat to seat), m'),
    }),
    'damper': Section({'bump': _damper_curve('compression'), 'rebound': _damper_curve('extension')}),
    'bump_stop': Section({
        'clearance': Field('float', positive, doc='damper compression from design before contact, m'),
        'rate': Field('float', nonneg, doc='linear rate once engaged, N/m'),
        'cubic_rate': Field('float', nonneg, default=0.0, doc='cubic term, N/m^3'),
    }),
    'rebound_stop': Section({
        'clearance': Field('float', positive, doc='damper extension from design before contact, m'),
        'rate': Field('float', nonneg, doc='linear rate once engaged, N/m'),
        'cubic_rate': Field('float', nonneg, default=0.0, doc='cubic term, N/m^3'),
    }),
    'antiroll_bar': Section({
        'rate': Field('float', nonneg, default=0.0,
                      doc='N/m of wheel-centre vertical travel difference L-R, at the wheel'),
    }, optional=True),
})

def _actuator(what, rate_unit, rate_range):
    """One actuator channel: dead time, then a first-order lag with a rate limit."""
    return Section({
        'dead_time': Field('float', in_range(0.0, 0.5), default=0.0,
                           doc=f'{what}: transport delay, s (rounded to whole model steps)'),
        'time_constant': Field('float', in_range(0.0, 2.0), default=0.0,
                               doc=f'{what}: first-order lag time constant, s (0 = none)'),
        'rate_limit': Field('float', in_range(*rate_range), default=None,
                            doc=f'{what}: rate limit, {rate_unit} (null = none)'),
    }, optional=True, doc=what)


# Optional tire keys' defaults (docs/CONFIG.md gives the sources); GimTire's defaults too.
DEFAULT_CARCASS_DAMPING_TIME = 0.010     # tau_c, s
DEFAULT_SLIDING_RELAXATION_TIME = 0.010  # tau_b, s
DEFAULT_SLIDING_LIMIT_TIME = 0.006       # t_q, s: rate (1 - q)/t_q at which a sliding deflection meets the limit

_TIRE = Section({
    'unloaded_radius': Field('float', positive, doc='m'),
    'width': Field('float', positive, doc='m'),
    'vertical_stiffness': Field('float', positive, doc='N/m'),
    'vertical_damping': Field('float', nonneg, doc='N s/m'),
    'longitudinal_stiffness': Field('float', positive,
                                    doc='CSLIP, dFx/dslip at zero slip at the nominal load, N'),
    'cornering_stiffness': Field('float', positive,
                                 doc='CALPHA, dFy/dalpha at the nominal load, N/rad'),
    'nominal_load': Field('float', nonneg, default=0.0,
                          doc='F_z0 of the load dependence (MF FNOMIN), N; 0 = constant stiffnesses'),
    'longitudinal_stiffness_load_variation': Field(
        'float', in_range(-5.0, 5.0), default=0.0,
        doc='a in K_s = K_s0 (F_z/F_z0) (1 + a dfz) exp(b dfz) (MF PKX2/PKX1), -'),
    'longitudinal_stiffness_load_exponent': Field(
        'float', in_range(-5.0, 5.0), default=0.0, doc='b in that law (MF PKX3), -'),
    'cornering_stiffness_peak_load': Field(
        'float', in_range(0.2, 10.0), default=1.0,
        doc='c in K_a = K_a0 sin(2 atan(r/c)) / sin(2 atan(1/c)), r = F_z/F_z0 (MF PKY2), -'),
    'camber_stiffness': Field('float', nonneg, doc='CGAMMA, N/rad'),
    'rolling_resistance': Field('float', in_range(0.0, 0.1), doc='C_rr, -'),
    'friction_static': Field('float', in_range(0.05, 3.0), doc='U0, mu at zero slip'),
    'friction_sliding': Field('float', in_range(0.05, 3.0), doc='U1, mu at full slide'),
    'relaxation_length_longitudinal': Field('float', positive, doc='m'),
    'relaxation_length_lateral': Field('float', positive, doc='m'),
    'carcass_damping_time': Field('float', positive, default=DEFAULT_CARCASS_DAMPING_TIME,
                                  doc='tau_c of the carcass damper in series with the contact, s'),
    'sliding_relaxation_time': Field('float', positive, default=DEFAULT_SLIDING_RELAXATION_TIME,
                                     doc='time constant relaxing the deflections of an airborne tire, s'),
    'sliding_limit_time': Field('float', positive, default=DEFAULT_SLIDING_LIMIT_TIME,
                                doc='t_q: a sliding deflection meets the friction limit at the rate (1 - q)/t_q, s'),
})

_AXLE = Section({
    'steered': Field('bool', doc='steered by the rack (front)'),
    'suspension': _SUSPENSION,
    'unsprung': Section({
        'mass': Field('float', positive, doc='per corner: carrier + wheel + brake + half the links, kg'),
        'inertia': _inertia('carrier+wheel non-spin part about the wheel centre', products=False),
    }),
    'wheel': Section({'spin_inertia': Field('float', positive, doc='wheel+tire+disc (+driveline), kg m^2')}),
    'tire': _TIRE,
})

SCHEMA = Section({
    'name': Field('str', doc='vehicle name'),
    'description': Field('str', default='', doc='free text'),
    'source_path': Field('str', default=None, doc='set by load_vehicle_config: the file it came from'),
    'tire_model': Field('enum', choices=('transient', 'steady'), default='transient',
                        doc="transient: carcass states (default); steady: the paper's steady-slip Gim tire"),
    'chassis': Section({
        'mass': Field('float', positive, doc='sprung mass, kg'),
        'cg': Field('vec3', doc='sprung CG in the design frame, m'),
        'inertia': _inertia('about the sprung CG, design-frame axes'),
    }),
    'imu': Section({'position': Field('vec3', default=None, doc='IMU point, design frame, m (default: chassis.cg)')},
                   optional=True),
    'axles': Section({'front': _AXLE, 'rear': _AXLE}),
    'steering': Section({
        'pinion_radius': Field('float', positive, doc='rack travel per pinion radian, m/rad'),
        'pinion_inertia': Field('float', positive, doc='pinion + column, kg m^2'),
        'rack_mass': Field('float', nonneg, doc='kg'),
        'column_stiffness': Field('float', positive, doc='column torsion spring, N m/rad'),
        'column_damping': Field('float', nonneg, doc='N m s/rad'),
        'steering_wheel_lock': Field('float', positive, doc='max |steering-wheel angle|, rad'),
        'rack_stop_stiffness': Field('float', positive, default=None,
                                     doc='rack end stops at the lock, referred to the pinion, N m/rad '
                                         '(default 10 x column_stiffness)'),
        'rack_stop_damping': Field('float', nonneg, default=20.0,
                                   doc='damping of the rack end stops while pressed, N m s/rad'),
    }),
    'powertrain': Section({
        'drive': Field('enum', choices=('fwd', 'rwd', 'awd'), doc='driven axle(s)'),
        'differential': Field('enum', choices=('inboard', 'outboard'), default='inboard',
                              doc='inboard: on the chassis (drive-shaft reaction on the chassis); '
                                  'outboard: on the axle / carrier (live axle, hub motors)'),
        'awd_front_share': Field('float', in_range(0.0, 1.0), default=0.5, doc='front torque share (awd only)'),
        'engine': Section({
            'speed': Field('floats', all_of(min_len(2), each(positive), increasing), doc='rpm, increasing'),
            'torque': Field('floats', each(nonneg), doc='full-throttle torque at each speed, N m'),
            'idle_speed': Field('float', positive, doc='rpm'),
            'drag_torque': Field('float', nonneg, doc='engine braking at zero throttle, N m'),
        }),
        'gear_ratios': Field('floats', all_of(min_len(1), each(positive)), doc='gearbox ratios, 1st first'),
        'final_drive': Field('float', positive, doc='-'),
        'efficiency': Field('float', all_of(positive, in_range(0.0, 1.0)), doc='driveline efficiency, -'),
        'shift_up_speed': Field('float', positive, doc='rpm'),
        'shift_down_speed': Field('float', positive, doc='rpm'),
        'converter_stall_speed': Field('float', positive, default=2500.0, doc='torque converter stall speed, rpm'),
        'converter_stall_torque_ratio': Field('float', in_range(1.0, 3.0), default=1.5,
                                              doc='torque multiplication at stall, -'),
        'min_shift_interval': Field('float', positive, default=1.0, doc='minimum time between shifts, s'),
    }),
    'brakes': Section({
        'max_torque_front': Field('float', nonneg, doc='per wheel at full pedal, N m'),
        'max_torque_rear': Field('float', nonneg, doc='per wheel at full pedal, N m'),
        'stick_time': Field('float', positive, default=0.008,
                            doc='time in which a held brake brings its wheel to rest relative to the carrier, s'),
    }),
    # opt-in actuator dynamics (model/actuators.py); absent or all defaults: the exact plant
    'actuators': Section({
        'steering': _actuator('steering-wheel position servo', 'rad/s of the steering wheel',
                              (0.1, 100.0)),
        'throttle': _actuator('engine torque response to the pedal', '1/s of pedal travel',
                              (0.1, 1000.0)),
        'brake': _actuator('brake pressure build-up', '1/s of pedal travel (pressure gradient / '
                           'full-pedal pressure)', (0.1, 1000.0)),
    }, optional=True, doc='actuator dynamics, opt-in'),
})


# ---------------------------------------------------------------------------- validation
def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(path, v):
    if not _is_number(v):
        raise VehicleConfigError(path, f'must be a number, got {type(v).__name__} {v!r}')
    if not math.isfinite(v):
        raise VehicleConfigError(path, f'must be finite, got {v!r}')
    return float(v)


def _convert(path, field, value):
    kind = field.kind
    if kind == 'float':
        return _number(path, value)
    if kind == 'bool':
        if not isinstance(value, bool):
            raise VehicleConfigError(path, f'must be true or false, got {value!r}')
        return value
    if kind in ('str', 'enum'):
        if not isinstance(value, str):
            raise VehicleConfigError(path, f'must be a string, got {type(value).__name__} {value!r}')
        choices = field.choices if kind == 'enum' and field.choices else None
        if choices and value not in choices:
            raise VehicleConfigError(path, f'must be one of {", ".join(choices)}, got {value!r}')
        return value
    if kind in ('vec3', 'floats'):
        n = 3 if kind == 'vec3' else field.length
        if not isinstance(value, (list, tuple)):
            raise VehicleConfigError(path, f'must be a list of {n or "some"} numbers, got {type(value).__name__} {value!r}')
        if n is not None and len(value) != n:
            raise VehicleConfigError(path, f'must have {n} elements, got {len(value)}')
        return [_number(f'{path}[{i}]', x) for i, x in enumerate(value)]
    raise AssertionError(f'schema kind {kind!r}')


# Physical ranges: a value can be well-formed (a positive, finite number) and still describe
# no road vehicle (a 1e-9 kg chassis, a 1 um wheel): the model then diverges at its first step
# or runs as nonsense. Each leaf named here must lie in [lo, hi] (every element for lists);
# '*' in a key path stands for both axles. Wide on purpose: a city car to a heavy truck.
PHYSICAL_RANGES = {
    'chassis.mass': (100.0, 60000.0, 'kg'),
    'chassis.inertia.ixx': (10.0, 1e6, 'kg m^2'),
    'chassis.inertia.iyy': (10.0, 1e6, 'kg m^2'),
    'chassis.inertia.izz': (10.0, 1e6, 'kg m^2'),
    'axles.*.unsprung.mass': (5.0, 2000.0, 'kg'),
    'axles.*.unsprung.inertia.ixx': (0.01, 500.0, 'kg m^2'),
    'axles.*.unsprung.inertia.iyy': (0.01, 500.0, 'kg m^2'),
    'axles.*.unsprung.inertia.izz': (0.01, 500.0, 'kg m^2'),
    'axles.*.wheel.spin_inertia': (0.05, 200.0, 'kg m^2'),
    'axles.*.suspension.spring.rate': (1e3, 2e6, 'N/m'),
    'axles.*.suspension.spring.free_length': (0.05, 2.0, 'm'),
    'axles.*.tire.unloaded_radius': (0.15, 1.5, 'm'),
    'axles.*.tire.width': (0.05, 1.2, 'm'),
    'axles.*.tire.vertical_stiffness': (2e4, 1e7, 'N/m'),
    'axles.*.tire.longitudinal_stiffness': (1e3, 2e6, 'N'),
    'axles.*.tire.cornering_stiffness': (1e3, 2e6, 'N/rad'),
    'axles.*.tire.relaxation_length_longitudinal': (0.005, 3.0, 'm'),
    'axles.*.tire.relaxation_length_lateral': (0.005, 3.0, 'm'),
    'axles.*.tire.carcass_damping_time': (1e-4, 1.0, 's'),
    'axles.*.tire.sliding_relaxation_time': (1e-4, 1.0, 's'),
    'axles.*.tire.sliding_limit_time': (1e-3, 1.0, 's'),
    'brakes.stick_time': (1e-3, 1.0, 's'),
    'steering.pinion_radius': (1e-3, 0.05, 'm/rad'),
    'steering.pinion_inertia': (1e-3, 10.0, 'kg m^2'),
    'steering.rack_mass': (0.0, 100.0, 'kg'),
    'steering.column_stiffness': (1.0, 1e5, 'N m/rad'),
    'steering.steering_wheel_lock': (0.5, 20.0, 'rad'),
    'powertrain.engine.idle_speed': (300.0, 3000.0, 'rpm'),
    'powertrain.engine.torque': (0.0, 2e4, 'N m'),
    'powertrain.gear_ratios': (0.2, 20.0, '-'),
    'powertrain.final_drive': (1.0, 20.0, '-'),
    'brakes.max_torque_front': (0.0, 5e4, 'N m'),
    'brakes.max_torque_rear': (0.0, 5e4, 'N m'),
}


def _physical_leaves(cfg):
    """(key path, value, (lo, hi, unit)) for every PHYSICAL_RANGES leaf of a validated config."""
    for pattern, limits in PHYSICAL_RANGES.items():
        for path in ([pattern.replace('*', a) for a in ('front', 'rear')] if '*' in pattern
                     else [pattern]):
            node = cfg
            for key in path.split('.'):
                node = node[key]
            yield path, node, limits


def _check_physical(cfg):
    for path, value, (lo, hi, unit) in _physical_leaves(cfg):
        for i, v in enumerate(value if isinstance(value, list) else [value]):
            if not lo <= v <= hi:
                where = f'{path}[{i}]' if isinstance(value, list) else path
                raise VehicleConfigError(where, f'{v:g} {unit} is not physical for a road vehicle: '
                                                f'must be in [{lo:g}, {hi:g}] {unit}')


def _validate_section(path, schema, data):
    """Check ``data`` against ``schema``; return a new dict with defaults filled."""
    if data is None and schema.optional:
        data = {}
    if not isinstance(data, dict):
        raise VehicleConfigError(path or '<top>', f'must be a mapping, got {type(data).__name__} {data!r}')
    unknown = sorted(set(map(str, data)) - set(schema))
    if unknown:
        raise VehicleConfigError(_join(path, unknown[0]),
                                 f'unknown key (typo?); allowed here: {", ".join(schema)}')
    out = {}
    for key, spec in schema.items():
        sub = _join(path, key)
        if isinstance(spec, Section):
            if key not in data and not spec.optional:
                raise VehicleConfigError(sub, 'missing section')
            out[key] = _validate_section(sub, spec, data.get(key))
            continue
        if key not in data or data[key] is None:
            if spec.default is REQUIRED:
                raise VehicleConfigError(sub, f'missing required key ({spec.doc})' if spec.doc else 'missing required key')
            out[key] = _copy(spec.default)
            continue
        if spec.kind == 'hardpoints':
            out[key] = data[key]          # checked per suspension type afterwards
            continue
        value = _convert(sub, spec, data[key])
        if spec.check is not None:
            msg = spec.check(value)
            if msg:
                raise VehicleConfigError(sub, msg)
        out[key] = value
    return out


def _join(path, key):
    return f'{path}.{key}' if path else str(key)


def _copy(v):
    return list(v) if isinstance(v, list) else v


def _check_suspension(path, axle):
    from .suspension import SUSPENSION_TYPES, KinematicsError, make_suspension
    susp = axle['suspension']
    type_name = susp['type']
    if type_name not in SUSPENSION_TYPES:
        raise VehicleConfigError(f'{path}.suspension.type',
                                 f'must be one of {", ".join(sorted(SUSPENSION_TYPES))}, got {type_name!r}')
    cls = SUSPENSION_TYPES[type_name]
    hp_path = f'{path}.suspension.hardpoints'
    hps = susp['hardpoints']
    if not isinstance(hps, dict):
        raise VehicleConfigError(hp_path, f'must be a mapping of point name -> [x, y, z], got {hps!r}')
    unknown = sorted(set(map(str, hps)) - set(cls.required_hardpoints))
    if unknown:
        raise VehicleConfigError(f'{hp_path}.{unknown[0]}',
                                 f'unknown hardpoint for {type_name} (typo?); expected: {", ".join(cls.required_hardpoints)}')
    checked = {}
    for name in cls.required_hardpoints:
        if name not in hps:
            raise VehicleConfigError(f'{hp_path}.{name}', f'missing hardpoint (required by {type_name})')
        checked[name] = _convert(f'{hp_path}.{name}', Field('vec3'), hps[name])
    susp['hardpoints'] = checked
    if checked['wheel_center'][1] <= 0.0:
        raise VehicleConfigError(f'{hp_path}.wheel_center',
                                 f'hardpoints are for the LEFT side: y must be > 0, got {checked["wheel_center"][1]}')
    if axle['steered'] and not cls.can_steer:
        raise VehicleConfigError(f'{path}.steered', f'{type_name} cannot be steered')
    # geometry check: the loop must close over the whole fit range
    try:
        kin = make_suspension(axle)
        r0, r1 = kin.variable_ranges(0)
        for x0 in (r0[0], 0.0, r0[1]):
            for x1 in ((r1[0], 0.0, r1[1]) if r1 else (0.0,)):
                kin.pose(0, x0, x1)
    except (KinematicsError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise VehicleConfigError(hp_path, f'{type_name} linkage does not close over the travel/steer range: {exc}') from None


def validate_vehicle_config(data, source='<config>'):
    """Validate a parsed YAML document; return the completed dict (raises VehicleConfigError)."""
    if not isinstance(data, dict):
        raise VehicleConfigError(source, f'top level must be a mapping, got {type(data).__name__}')
    cfg = _validate_section('', SCHEMA, data)
    _check_physical(cfg)
    for axle in ('front', 'rear'):
        path = f'axles.{axle}'
        for curve in ('bump', 'rebound'):
            c = cfg['axles'][axle]['suspension']['damper'][curve]
            if len(c['forces']) != len(c['velocities']):
                raise VehicleConfigError(f'{path}.suspension.damper.{curve}.forces',
                                         f'must have as many values as velocities ({len(c["velocities"])}), got {len(c["forces"])}')
        _check_suspension(path, cfg['axles'][axle])
    if not cfg['axles']['front']['steered']:
        raise VehicleConfigError('axles.front.steered', 'the front axle must be steered (rack and pinion)')
    if cfg['axles']['rear']['steered']:
        raise VehicleConfigError('axles.rear.steered', 'rear steering is not modelled')
    eng = cfg['powertrain']['engine']
    if len(eng['torque']) != len(eng['speed']):
        raise VehicleConfigError('powertrain.engine.torque',
                                 f'must have as many values as speed ({len(eng["speed"])}), got {len(eng["torque"])}')
    pt = cfg['powertrain']
    if not pt['shift_down_speed'] < pt['shift_up_speed']:
        raise VehicleConfigError('powertrain.shift_down_speed',
                                 f'must be < shift_up_speed ({pt["shift_up_speed"]}), got {pt["shift_down_speed"]}')
    if cfg['imu']['position'] is None:
        cfg['imu']['position'] = list(cfg['chassis']['cg'])
    return cfg


def _resolve(name_or_path):
    try:
        from vehicle_sim.paths import vehicle_config_path
    except ImportError:
        vehicle_config_path = None
    if vehicle_config_path is not None:
        return Path(vehicle_config_path(name_or_path))
    p = Path(os.fspath(name_or_path)).expanduser()
    if p.is_file():
        return p
    candidate = Path(__file__).resolve().parents[2] / 'config' / 'vehicles' / f'{p}.yaml'
    if candidate.is_file():
        return candidate
    raise FileNotFoundError(f'unknown vehicle {name_or_path!r} (no file, no {candidate})')


def read_small_text(path, what, limit=MAX_FILE_BYTES):
    """The UTF-8 text of a small input file (vehicle, tolerance, parameter file). Raises
    OSError (cannot read) or ValueError naming the reason in one line, without the path:
    larger than ``limit`` bytes (refused unread: no /dev/zero or multi-GB file in memory),
    or not UTF-8 text (a binary file)."""
    with open(path, 'rb') as f:
        raw = f.read(limit + 1)
    if len(raw) > limit:
        raise ValueError(f'larger than {limit >> 10} KiB: not a {what}')
    try:
        return raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise ValueError(f'not a text (UTF-8 YAML) file: byte {exc.start} is '
                         f'{raw[exc.start:exc.start + 1]!r}') from None


def load_vehicle_config(name_or_path):
    """Load ``config/vehicles/<name>.yaml`` (or a path): validated dict with defaults filled.

    Raises FileNotFoundError for an unknown name and VehicleConfigError for a bad file.
    """
    path = _resolve(name_or_path)
    try:
        text = read_small_text(path, 'vehicle file (the shipped ones are ~10 KiB)')
    except OSError as exc:
        raise VehicleConfigError(str(path), f'cannot read: {exc.strerror or exc}') from None
    except ValueError as exc:
        raise VehicleConfigError(str(path), str(exc)) from None
    try:
        try:
            data = yaml.load(text, Loader=_Loader)
        except yaml.YAMLError:
            data = yaml.load(text, Loader=_PythonLoader)     # its wording of the problem
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f'{path}:{mark.line + 1}' if mark is not None else str(path)
        problem = ' '.join(str(getattr(exc, 'problem', None) or exc).split())
        raise VehicleConfigError(where, f'YAML syntax error: {problem}') from None
    cfg = validate_vehicle_config(data, str(path))
    cfg['source_path'] = str(path)
    return cfg


def list_vehicles():
    """Names of the shipped vehicle configurations."""
    try:
        from vehicle_sim.paths import vehicle_names
    except ImportError:
        folder = Path(__file__).resolve().parents[2] / 'config' / 'vehicles'
        return sorted(p.stem for p in folder.glob('*.yaml'))
    return vehicle_names()


def schema_table():
    """(key path, kind, default, doc) rows of the schema, for docs and `vehicle-sim validate`."""
    rows = []

    def walk(prefix, sec):
        for key, spec in sec.items():
            path = _join(prefix, key)
            if isinstance(spec, Section):
                walk(path, spec)
            else:
                default = 'required' if spec.default is REQUIRED else spec.default
                rows.append((path, spec.kind, default, spec.doc))
    walk('', SCHEMA)
    return rows
