"""Replay report: ``report.json`` (schema below), ``report.md`` and PNG plots.

report.json (keys are stable; new keys may be added, none renamed or removed within a
schema_version)::

    {
      "schema": "vehicle_sim.replay_report", "schema_version": 1,
      "generated_by": "vehicle_sim <version>",
      "tolerances": "<tolerance file>",
      "exit_code": 0 | 1 | 2,            # 2 if any bag could not run, else 1 if any failed
      "summary": {"bags": N, "pass": N, "fail": N, "no_reference": N, "error": N},
      "plots": {"enabled": bool, "note": str | null},   # why plots are missing, if they are
      "bags": [                          # in input order
        {"input": str, "output": str | null,
         "status": "pass" | "fail" | "no_reference" | "error", "exit_code": 0 | 1 | 2,
         "error": str | null,            # the one-line problem when status == "error"
         "storage": "mcap" | "sqlite3" | "ros1" | null,
         "vehicle": str, "integrator": str, "step_s": float,
         "input_source": "applied_inputs" | "commands",
         "commands": {"steering"|"throttle"|"brake":
                      {"topic": str, "type": str, "samples": int, "rejected": int,
                       "convention": "angle" | "normalized" | "pedal" | "joy"} | null,
                      "joy" | "applied_inputs": {...} (same fields)},
         "setup": {"vehicle", "integrator", "step_s", "initial_speed", "initial_pose": [x, y, yaw],
                   "road", "source": {key: "option" | "metadata" | "reference odom at t0" |
                                           "default"}},
         "identical_payloads": {topic: [identical, compared] | null},   # CDR bytes equal to the
                                         # reference message at the same log time
         "t0_ns": int,                   # bag time of simulation time 0
         "steps": int, "sim_duration_s": float,
         "wall_time_s": float, "sim_seconds_per_wall_second": float,
         "output_messages": {topic: count},
         "signals_compared": int, "signals_failed": int, "failed_signals": [name, ...],
         "signals": [                    # sorted by name
           {"name": "<topic>:<path>", "topic": str, "path": str,
            "n_reference": int, "n_compared": int, "n_excluded": int,
            "rms": float | null, "max_abs_error": float | null, "t_max_error_s": float | null,
            "mean_error": float | null, "nrms": float | null, "ref_range": float | null,
            "tolerance": {"rule": str, "rms": float|null, "max": float|null,
                          "nrms": float|null, "atol": float},
            "verdict": "pass" | "fail",
            "failed": [check, ...],      # 'rms', 'max', 'nrms', 'missing_in_replay', 'no_overlap',
                                         # 'replay_not_finite'
            "plot": "<path relative to the report dir>" | null}]}]
    }

Errors are signal minus reference (replay - reference), in the signal's SI unit; times in s
since simulation time 0.
"""
import json
import math
import os
import re
from pathlib import Path

SCHEMA = 'vehicle_sim.replay_report'
SCHEMA_VERSION = 1


def batch_exit_code(bag_results):
    codes = [b['exit_code'] for b in bag_results]
    if any(c == 2 for c in codes):
        return 2
    return 1 if any(c == 1 for c in codes) else 0


def _version():
    try:
        from vehicle_sim import __version__
        return __version__
    except Exception:  # pragma: no cover
        return 'unknown'


def build_report(bag_results, tolerances_source, plots_enabled, plots_note=None):
    summary = {'bags': len(bag_results)}
    for status in ('pass', 'fail', 'no_reference', 'error'):
        summary[status] = sum(1 for b in bag_results if b['status'] == status)
    return {
        'schema': SCHEMA, 'schema_version': SCHEMA_VERSION,
        'generated_by': f'vehicle_sim {_version()}',
        'tolerances': str(tolerances_source),
        'exit_code': batch_exit_code(bag_results),
        'summary': summary,
        'plots': {'enabled': bool(plots_enabled), 'note': plots_note},
        'bags': list(bag_results),
    }


def safe_name(text):
    """File-system-safe version of a signal or bag name."""
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', text).strip('_') or 'signal'


# -- plots -----------------------------------------------------------------------------------
def matplotlib_status():
    """(available, note): the Agg backend of matplotlib, imported lazily."""
    try:
        import matplotlib
        matplotlib.use('Agg', force=True)
        import matplotlib.pyplot  # noqa: F401
    except Exception as err:  # ImportError or a broken install
        return False, f'matplotlib not available ({type(err).__name__}: {err}); plots skipped'
    return True, None


class Plotter:
    """Draws reference vs replay and the error of one signal into one PNG.

    One Agg figure is reused for every signal (lines updated in place, fixed layout): a new
    figure plus tight_layout per signal costs several times more.
    """

    def __init__(self):
        import matplotlib
        matplotlib.use('Agg', force=True)
        import matplotlib.pyplot as plt
        self._plt = plt
        self.fig, (self.ax_val, self.ax_err) = plt.subplots(
            2, 1, sharex=True, figsize=(8, 5), dpi=80, gridspec_kw={'height_ratios': (3, 2)})
        self.fig.subplots_adjust(left=0.11, right=0.97, top=0.93, bottom=0.10, hspace=0.28)
        ax_val, ax_err = self.ax_val, self.ax_err
        (self.line_ref,) = ax_val.plot([], [], color='0.2', lw=1.6, label='reference')
        (self.line_rep,) = ax_val.plot([], [], color='tab:orange', lw=1.0, ls='--', label='replay')
        (self.line_err,) = ax_err.plot([], [], color='tab:red', lw=1.0)
        self.tol_lines = [ax_err.axhline(0.0, color='0.5', ls=':', lw=1.0) for _ in range(2)]
        self.t_max_line = ax_err.axvline(0.0, color='0.6', lw=0.8)
        ax_val.set_ylabel('value (SI)')
        ax_val.legend(loc='upper left', fontsize=8)
        ax_err.set_ylabel('replay - ref')
        ax_err.set_xlabel('time (s)')
        for ax in (ax_val, ax_err):
            ax.grid(True, alpha=0.3)

    def plot(self, path, result, trace):
        t = trace['t_ref_s']
        self.line_ref.set_data(t, trace['reference'])
        self.line_rep.set_data(t, trace['replay'])
        self.line_err.set_data(t, trace['error'])
        tol_max = result['tolerance'].get('max')
        for sign, line in zip((1, -1), self.tol_lines):
            line.set_visible(tol_max is not None)
            if tol_max is not None:
                line.set_ydata([sign * tol_max] * 2)
        t_max = result['t_max_error_s']
        self.t_max_line.set_visible(t_max is not None)
        if t_max is not None:
            self.t_max_line.set_xdata([t_max] * 2)
        for ax in (self.ax_val, self.ax_err):
            ax.relim(visible_only=True)
            ax.autoscale_view()
        self.ax_val.set_title(f"{result['name']}  [{result['verdict'].upper()}]", fontsize=9)
        self.ax_err.set_title(f"RMS {_fmt(result['rms'])}  max {_fmt(result['max_abs_error'])} "
                              f"at {_fmt(t_max)} s", fontsize=8)
        self.fig.savefig(path, metadata={'Software': None})

    def close(self):
        self._plt.close(self.fig)


def write_plots(report_dir, label, results, traces, which='all'):
    """Write PNGs for the compared signals (``which``: 'all' or 'failed'); set result['plot']."""
    chosen = [r for r in results if r['name'] in traces and (which == 'all' or r['verdict'] == 'fail')]
    if not chosen:
        return
    plot_dir = Path(report_dir) / 'plots' / safe_name(label)
    plot_dir.mkdir(parents=True, exist_ok=True)
    plotter = Plotter()
    try:
        for result in chosen:
            path = plot_dir / f"{safe_name(result['name'])}.png"
            plotter.plot(path, result, traces[result['name']])
            result['plot'] = os.path.relpath(path, report_dir)
    finally:
        plotter.close()


# -- writing ---------------------------------------------------------------------------------
def _fmt(value, digits=4):
    if value is None:
        return '-'
    if isinstance(value, float) and (value == 0.0 or math.isfinite(value)):
        return f'{value:.{digits}g}'
    return str(value)


def _limits(tol):
    parts = [f'{k}<={_fmt(tol[k], 3)}' for k in ('rms', 'max', 'nrms') if tol.get(k) is not None]
    return ', '.join(parts) or 'none'


def markdown(report):
    lines = ['# Replay report', '']
    s = report['summary']
    lines.append(f"{s['bags']} bag(s): {s['pass']} pass, {s['fail']} fail, "
                 f"{s['no_reference']} without reference, {s['error']} could not run; "
                 f"exit code {report['exit_code']}. Tolerances: `{report['tolerances']}`.")
    if report['plots']['note']:
        lines += ['', f"Note: {report['plots']['note']}"]
    lines += ['', '| bag | status | sim time (s) | sim s / wall s | signals failed / compared '
                  '| worst signal (nrms) |', '|---|---|---|---|---|---|']
    for bag in report['bags']:
        worst = '-'
        compared = [r for r in bag.get('signals', []) if r['rms'] is not None]
        if compared:
            key = max(compared, key=lambda r: (r['verdict'] == 'fail', r['nrms'] or 0.0))
            worst = f"`{key['name']}` ({_fmt(key['nrms'], 3)})"
        status = bag['status'] if bag['status'] != 'error' else f"error: {bag['error']}"
        lines.append(f"| `{bag['input']}` | {status} | {_fmt(bag.get('sim_duration_s'))} | "
                     f"{_fmt(bag.get('sim_seconds_per_wall_second'), 3)} | "
                     f"{bag.get('signals_failed', 0)} / {bag.get('signals_compared', 0)} | {worst} |")
    for bag in report['bags']:
        lines += ['', f"## `{bag['input']}`: {bag['status']}", '']
        if bag['status'] == 'error':
            lines.append(f"Could not run: {bag['error']}")
            continue
        cmds = ', '.join(f"{k} <- `{v['topic']}` ({v['convention']}, {v['samples']} samples)"
                         for k, v in (bag.get('commands') or {}).items() if v)
        lines.append(f"Output `{bag['output']}`; vehicle `{bag['vehicle']}`, integrator "
                     f"{bag['integrator']}, step {bag['step_s']} s, {bag['steps']} steps; inputs "
                     f"from {bag['input_source']}{': ' + cmds if cmds else ''}.")
        if not bag['signals']:
            lines += ['', 'No reference outputs in the input bag: nothing compared.']
            continue
        lines += ['', '| signal | n | RMS | max err | at (s) | NRMS | limits | verdict |',
                  '|---|---|---|---|---|---|---|---|']
        for r in bag['signals']:
            verdict = r['verdict'] if not r['failed'] else f"{r['verdict']} ({', '.join(r['failed'])})"
            name = f"[{r['name']}]({r['plot']})" if r['plot'] else r['name']
            lines.append(f"| {name} | {r['n_compared']} | {_fmt(r['rms'])} | "
                         f"{_fmt(r['max_abs_error'])} | {_fmt(r['t_max_error_s'])} | "
                         f"{_fmt(r['nrms'], 3)} | {_limits(r['tolerance'])} | {verdict} |")
    return '\n'.join(lines) + '\n'


def report_json(report, indent='  '):
    """report.json's text: the structure indented, each bag's signal records one per line
    (the file reads as a table; json's C encoder writes the records, where indent=2 would
    take its pure-Python encoder, ~5x the time, for a few hundred lines per bag)."""
    def text(value, pad, key=None):
        if isinstance(value, dict) and value:
            inner = pad + indent
            items = (f'{inner}{json.dumps(str(k))}: {text(v, inner, k)}' for k, v in value.items())
            return '{\n' + ',\n'.join(items) + f'\n{pad}}}'
        if isinstance(value, list) and value and key in ('bags', 'signals'):
            inner = pad + indent
            rows = (f'{inner}{text(v, inner) if key == "bags" else _one_line(v)}' for v in value)
            return '[\n' + ',\n'.join(rows) + f'\n{pad}]'
        return _one_line(value)
    return text(report, '') + '\n'


def _one_line(value):
    return json.dumps(value, allow_nan=False)


def write_report(report_dir, report):
    """Write report.json and report.md into report_dir; return their paths."""
    report_dir = Path(report_dir)
    report_dir.mkdir(parents=True, exist_ok=True)
    json_path = report_dir / 'report.json'
    md_path = report_dir / 'report.md'
    json_path.write_text(report_json(report), encoding='utf-8')
    md_path.write_text(markdown(report), encoding='utf-8')
    return json_path, md_path
