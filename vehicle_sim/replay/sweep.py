"""Vehicle variants for `vehicle-sim sweep`: changes applied to the loaded config dict.

A variant is a name and {dotted path: value}; the path addresses the dict of
vehicle_sim.model.config.load_vehicle_config (``chassis.mass``,
``axles.front.tire.friction_static``), a ``*`` part every key at that level
(``axles.*.tire.friction_static``: front and rear). The model itself is not touched.

``--vary PATH=SPEC`` specs: ``+-10%`` (two variants: -10 % and +10 % of the vehicle's value),
``+-0.05`` (minus and plus that amount), ``0.8,1.0`` (those values). Several ``--vary`` give
their product; the unchanged vehicle comes first as ``nominal``. A YAML file gives the
variants by name: ``{name: {path: value, ...}, ...}``.
"""
import copy
import itertools
import math


def _targets(config, path):
    """[(parent dict, key)] the dotted ``path`` addresses (``*`` = every key)."""
    nodes = [(None, None, config)]
    for part in path.split('.'):
        nxt = []
        for _, _, node in nodes:
            if not isinstance(node, dict):
                continue
            keys = list(node) if part == '*' else [part] if part in node else []
            nxt.extend((node, k, node[k]) for k in keys)
        nodes = nxt
    found = [(parent, key) for parent, key, value in nodes
             if isinstance(value, (int, float)) and not isinstance(value, bool)]
    if not found:
        raise ValueError(f'--vary {path}: no number at that path of the vehicle config '
                         f'(top-level keys: {", ".join(sorted(config))})')
    return found


def apply_variant(config, changes):
    """A deep copy of ``config`` with {path: value or callable(old) -> new} applied."""
    cfg = copy.deepcopy(config)
    for path, value in changes.items():
        for parent, key in _targets(cfg, path):
            new = value(parent[key]) if callable(value) else value
            if not isinstance(new, (int, float)) or isinstance(new, bool) or not math.isfinite(new):
                raise ValueError(f'variant {path}={new!r}: not a finite number')
            parent[key] = float(new)
    return cfg


def _spec_options(path, spec):
    """[(label, value or function)] for one --vary PATH=SPEC."""
    spec = spec.strip()
    try:
        if spec.startswith('+-'):
            amount = spec[2:]
            if amount.endswith('%'):
                f = float(amount[:-1]) / 100.0
                return [(f'{path}-{amount}', lambda v, f=f: v * (1.0 - f)),
                        (f'{path}+{amount}', lambda v, f=f: v * (1.0 + f))]
            d = float(amount)
            return [(f'{path}-{amount}', lambda v, d=d: v - d), (f'{path}+{amount}', lambda v, d=d: v + d)]
        values = [float(v) for v in spec.split(',') if v.strip()]
    except ValueError:
        values = []
    if not values or not all(math.isfinite(v) for v in values):
        raise ValueError(f'--vary {path}={spec}: expected +-N%, +-N or a list of numbers a,b,...')
    return [(f'{path}={v:g}', v) for v in values]


def variants_from_options(varies, config):
    """[(name, config dict)]: nominal first, then the product of the --vary PATH=SPEC items."""
    axes = []
    for item in varies:
        path, sep, spec = item.partition('=')
        if not sep or not path.strip():
            raise ValueError(f'--vary {item}: expected PATH=SPEC, e.g. chassis.mass=+-10%')
        _targets(config, path.strip())                 # the path must exist
        axes.append([(label, {path.strip(): value}) for label, value in _spec_options(path.strip(), spec)])
    result = [('nominal', copy.deepcopy(config))]
    for combo in itertools.product(*axes) if axes else ():
        changes = {}
        for _, change in combo:
            changes.update(change)
        result.append((','.join(label for label, _ in combo), apply_variant(config, changes)))
    return result


def variants_from_file(path, config):
    """[(name, config dict)] from a YAML {name: {path: value}}; nominal first unless named."""
    import yaml
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as err:
        raise ValueError(f'cannot read the variants file {path}: {err}') from None
    if not isinstance(doc, dict) or not all(isinstance(v, dict) for v in doc.values()):
        raise ValueError(f'{path}: expected {{variant name: {{config path: value}}}}')
    result = [] if 'nominal' in doc else [('nominal', copy.deepcopy(config))]
    return result + [(str(name), apply_variant(config, changes)) for name, changes in doc.items()]
