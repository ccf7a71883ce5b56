"""Comparison tolerances for `vehicle-sim replay` (YAML; defaults in config/replay_tolerances.yaml).

File layout (every key optional except `rules` entries' `match`)::

    version: 1
    default: {rms: ..., max: ..., nrms: ..., atol: ...}   # for signals no rule matches
    rules:                                               # first match wins
      - match: "*:twist.twist.linear.x"                  # pattern over '<topic>:<path>'
        rms: 0.02          # limit on the RMS error, signal units
        max: 0.10          # limit on the largest absolute error, signal units
        nrms: 0.05         # limit on RMS error / reference range (peak-to-peak), dimensionless
        atol: 1.0e-9       # noise floor: a signal whose max error <= atol passes outright
      - match: "/vehicle/imu:orientation.*"
        skip: true         # not compared

Patterns: ``*`` matches any run of characters, ``?`` any one character, everything else
(brackets included, so ``position[front_left_wheel]`` is literal) matches itself; ``match`` may
also be a list of such patterns.

A signal passes when every limit that is given (not null) holds, or when its largest error is
within `atol`. `nrms` is not applied where the reference range is 0.
"""
import re
from dataclasses import dataclass
from pathlib import Path

from .errors import one_line

LIMIT_KEYS = ('rms', 'max', 'nrms', 'atol')
RULE_KEYS = frozenset(LIMIT_KEYS + ('match', 'skip', 'note'))


class ToleranceError(ValueError):
    """The tolerance file is unusable; the message names the file and the key."""


@dataclass(frozen=True)
class Tolerance:
    rms: object = None
    max: object = None
    nrms: object = None
    atol: float = 0.0
    skip: bool = False
    rule: str = 'default'

    def as_dict(self):
        return {'rule': self.rule, 'rms': self.rms, 'max': self.max, 'nrms': self.nrms,
                'atol': self.atol}


def default_tolerances_path():
    """config/replay_tolerances.yaml of the installed package (see vehicle_sim.paths)."""
    from vehicle_sim.paths import config_dir
    return config_dir() / 'replay_tolerances.yaml'


def compile_pattern(pattern):
    """Pattern (``*`` and ``?`` wildcards, all else literal) -> compiled full-match regex."""
    parts = []
    for ch in pattern:
        parts.append('.*' if ch == '*' else '.' if ch == '?' else re.escape(ch))
    return re.compile(''.join(parts) + r'\Z', re.DOTALL)


def _limits(source, where, entry):
    values = {}
    for key in LIMIT_KEYS:
        value = entry.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
            raise ToleranceError(f'{source}: {where}.{key} must be a number >= 0, got {value!r}')
        values[key] = float(value)
    return values


class Tolerances:
    """Parsed tolerance rules; `lookup(name)` gives the Tolerance for a signal name."""

    def __init__(self, data, source='<tolerances>'):
        self.source = str(source)
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ToleranceError(f'{source}: top level must be a mapping')
        unknown = set(data) - {'version', 'default', 'rules'}
        if unknown:
            raise ToleranceError(f'{source}: unknown key(s) {sorted(unknown)}')
        if data.get('version', 1) != 1:
            raise ToleranceError(f'{source}: version must be 1, got {data.get("version")!r}')
        default = data.get('default') or {}
        if not isinstance(default, dict):
            raise ToleranceError(f'{source}: default must be a mapping')
        bad = set(default) - set(LIMIT_KEYS)
        if bad:
            raise ToleranceError(f'{source}: default: unknown key(s) {sorted(bad)}')
        self.default = Tolerance(**_limits(source, 'default', default), rule='default')
        rules = data.get('rules') or []
        if not isinstance(rules, list):
            raise ToleranceError(f'{source}: rules must be a list')
        self.rules = []
        for i, entry in enumerate(rules):
            where = f'rules[{i}]'
            match = entry.get('match') if isinstance(entry, dict) else None
            patterns = [match] if isinstance(match, str) else match
            if (not isinstance(patterns, list) or not patterns
                    or not all(isinstance(p, str) and p for p in patterns)):
                raise ToleranceError(f'{source}: {where} needs "match": a pattern or a list of them')
            bad = set(entry) - RULE_KEYS
            if bad:
                raise ToleranceError(f'{source}: {where}: unknown key(s) {sorted(bad)}')
            tol = Tolerance(**_limits(source, where, entry), skip=bool(entry.get('skip', False)),
                            rule=' | '.join(patterns))
            self.rules.append(([compile_pattern(p) for p in patterns], tol))
        # the rules as one regex, a named group each: re tries the alternatives in order, so
        # the group that matched is the first rule that matches (one match per signal)
        self._first_rule = re.compile('|'.join(
            f'(?P<r{i}>{"|".join(p.pattern for p in patterns)})'
            for i, (patterns, _) in enumerate(self.rules)) or r'(?!)', re.DOTALL)

    def lookup(self, name):
        """The tolerance of the first rule with a pattern matching ``name``, else the default."""
        found = self._first_rule.match(name)
        return self.rules[int(found.lastgroup[1:])][1] if found else self.default


def load_tolerances(path=None):
    """Load a tolerance file (None: the shipped defaults). Raises ToleranceError."""
    import yaml
    path = Path(path) if path is not None else default_tolerances_path()
    from vehicle_sim.model.config import read_small_text
    try:
        text = read_small_text(path, 'tolerance file')
    except OSError as err:
        raise ToleranceError(f'{path}: cannot read tolerance file: {err.strerror or err}') from None
    except ValueError as err:
        raise ToleranceError(f'{path}: {err}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ToleranceError(f'{path}: not valid YAML: {one_line(err)}') from None
    return Tolerances(data, source=path)
