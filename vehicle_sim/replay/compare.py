"""Signal-by-signal comparison of a replay against the reference outputs in the input bag.

Time alignment: the replay series is linearly interpolated onto the reference's own time
stamps (where stamps coincide, the replay value is taken as is, so an identical run gives an
error of exactly 0). Reference samples outside the replay's time span, and non-finite
reference samples, are left out and counted.

Per signal (units of the signal unless stated):
  rms            sqrt(mean(e^2)), e = replay - reference
  max_abs_error  max |e|;  t_max_error_s: reference time of it, s since the bag start
  mean_error     mean(e) (bias)
  ref_range      max - min of the reference over the compared samples
  nrms           rms / ref_range (None where ref_range is 0)
"""
import math

import numpy as np

PASS, FAIL = 'pass', 'fail'


def interpolate_onto(t_src, v_src, t_dst):
    """Values of the series (t_src, v_src) at times t_dst (all int64 ns; t_src sorted)."""
    out = np.interp(t_dst.astype(np.float64), t_src.astype(np.float64), v_src)
    idx = np.searchsorted(t_src, t_dst)
    idx_ok = idx < len(t_src)
    exact = np.zeros(len(t_dst), dtype=bool)
    exact[idx_ok] = t_src[idx[idx_ok]] == t_dst[idx_ok]
    out[exact] = v_src[idx[exact]]
    return out


def _finite_or_none(value):
    value = float(value)
    return value if math.isfinite(value) else None


def compare_series(reference, replay, tolerance):
    """Compare two signals.Series; return the per-signal result dict (report schema)."""
    result = {
        'name': reference.name, 'topic': reference.topic, 'path': reference.path,
        'n_reference': int(len(reference.values)), 'n_compared': 0, 'n_excluded': 0,
        'rms': None, 'max_abs_error': None, 't_max_error_s': None, 'mean_error': None,
        'nrms': None, 'ref_range': None, 'tolerance': tolerance.as_dict(),
        'verdict': FAIL, 'failed': [], 'plot': None,
    }
    if replay is None:
        result['failed'] = ['missing_in_replay']
        return result, None
    rep_ok = np.isfinite(replay.values)
    t_rep, v_rep = replay.time_ns[rep_ok], replay.values[rep_ok]
    if len(t_rep) == 0:
        result['failed'] = ['replay_not_finite']
        return result, None
    t_ref, v_ref = reference.time_ns, reference.values
    keep = np.isfinite(v_ref) & (t_ref >= t_rep[0]) & (t_ref <= t_rep[-1])
    result['n_excluded'] = int(len(t_ref) - np.count_nonzero(keep))
    t_ref, v_ref = t_ref[keep], v_ref[keep]
    if len(t_ref) == 0:
        result['failed'] = ['no_overlap']
        return result, None
    if np.count_nonzero(rep_ok) != len(replay.values):
        result['failed'].append('replay_not_finite')
    v_on_ref = interpolate_onto(t_rep, v_rep, t_ref)
    err = v_on_ref - v_ref
    abs_err = np.abs(err)
    i_max = int(np.argmax(abs_err))
    rms = float(np.sqrt(np.mean(err * err)))
    ref_range = float(np.max(v_ref) - np.min(v_ref))
    nrms = rms / ref_range if ref_range > 0.0 else None
    result.update({
        'n_compared': int(len(t_ref)),
        'rms': _finite_or_none(rms),
        'max_abs_error': _finite_or_none(abs_err[i_max]),
        't_max_error_s': float(t_ref[i_max]) / 1e9,
        'mean_error': _finite_or_none(np.mean(err)),
        'nrms': None if nrms is None else _finite_or_none(nrms),
        'ref_range': _finite_or_none(ref_range),
    })
    failed = result['failed']
    max_err = float(abs_err[i_max])
    if not (max_err <= tolerance.atol):
        checks = (('rms', rms, tolerance.rms), ('max', max_err, tolerance.max),
                  ('nrms', nrms, tolerance.nrms))
        for key, value, limit in checks:
            if limit is None or value is None:
                continue
            if not value <= limit:  # also catches NaN
                failed.append(key)
    result['verdict'] = PASS if not failed else FAIL
    trace = {'t_ref_s': t_ref.astype(np.float64) / 1e9, 'reference': v_ref,
             'replay': v_on_ref, 'error': err}
    return result, trace


def compare_topics(reference_series, replay_series, tolerances):
    """Compare every reference signal not skipped by the tolerances.

    reference_series, replay_series: {full name: Series}. Returns (results list sorted by
    name, {name: trace} for plotting).
    """
    results, traces = [], {}
    for name in sorted(reference_series):
        tol = tolerances.lookup(name)
        if tol.skip:
            continue
        replay = replay_series.get(name)
        if not np.any(np.isfinite(reference_series[name].values)) and (
                replay is None or not np.any(np.isfinite(replay.values))):
            continue   # not a value on either side (e.g. NaN = not modelled by design)
        result, trace = compare_series(reference_series[name], replay, tol)
        results.append(result)
        if trace is not None:
            traces[name] = trace
    return results, traces
