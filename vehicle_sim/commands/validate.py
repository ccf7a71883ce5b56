"""`vehicle-sim validate [--out DIR] [--quick]`: paper reproduction + independent references.

Writes DIR/report.md, DIR/results.json and PNG figures (matplotlib, optional). See
docs/VALIDATION.md. ``--quick`` is the CI-sized run (< 2 min on 2 cores); the full run
reproduces Tables 1-2 at 1-6 ms against an RK4 0.25 ms reference (several minutes).
Exit status: 0 when every check passes, 1 when a check fails, 2 on a usage error.
"""

from __future__ import annotations

import sys


def add_arguments(p):
    p.add_argument('--out', default='validation_report', help='output directory (default ./validation_report)')
    p.add_argument('--quick', action='store_true', help='CI-sized run (short manoeuvres, fewer step sizes)')
    p.add_argument('--vehicle', default='sedan_macpherson', help='vehicle config name or path')
    p.add_argument('--no-figures', action='store_true', help='skip the PNG figures')


def main(args) -> int:
    from ..validation.report import run_validation
    try:
        res = run_validation(args.out, quick=args.quick, vehicle=args.vehicle,
                             figures=not getattr(args, 'no_figures', False),
                             log=lambda s: print(s, flush=True))
    except (OSError, ValueError) as exc:
        print(f'vehicle-sim validate: {exc}', file=sys.stderr)
        return 2
    from ..validation.report import blocking_failures
    checks = res.get('checks') or []
    failed = blocking_failures(checks)
    known = [c for c in checks if not c['pass'] and c.get('known_difference')]
    print(f'checks: {len(checks) - len(failed) - len(known)} of {len(checks)} pass, '
          f'{len(known)} known difference(s)')
    for c in known:
        print(f'KNOWN DIFFERENCE {c["name"]}: {c["message"]}; {c["known_difference"]}')
    for c in failed:
        print(f'FAIL {c["name"]}: {c["message"]}')
    return 1 if failed or not checks else 0
