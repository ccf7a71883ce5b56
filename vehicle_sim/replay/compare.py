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


def _new_result(reference, tolerance):
    return {
        'name': reference.name, 'topic': reference.topic, 'path': reference.path,
        'n_reference': int(len(reference.values)), 'n_compared': 0, 'n_excluded': 0,
        'rms': None, 'max_abs_error': None, 't_max_error_s': None, 'mean_error': None,
        'nrms': None, 'ref_range': None, 'tolerance': tolerance.as_dict(),
        'verdict': FAIL, 'failed': [], 'plot': None,
    }


def compare_series(reference, replay, tolerance):
    """Compare two signals.Series; return the per-signal result dict (report schema)."""
    result = _new_result(reference, tolerance)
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
    trace, = _judge([result], [tolerance], t_ref, v_ref[None, :], v_on_ref[None, :])
    return result, trace


def _judge(results, tolerances, t_ref, v_ref, v_on_ref):
    """Fill in the statistics and verdicts of signals compared at the same times ``t_ref``
    (one row of v_ref and v_on_ref, (m, n) float64, per result); returns their traces. The
    sums row by row: numpy sums a row of a 2-d array in another order than the same numbers
    alone (other last bits), and a signal must get the same numbers either way."""
    err = v_on_ref - v_ref
    abs_err = np.abs(err)
    i_max = np.argmax(abs_err, axis=1)
    n = err.shape[1]                            # np.mean(row) is add.reduce(row) / n
    rms = [np.sqrt(np.add.reduce(row) / n) for row in err * err]
    mean = [np.add.reduce(row) / n for row in err]
    ref_range = np.max(v_ref, axis=1) - np.min(v_ref, axis=1)
    t_ref_s = t_ref.astype(np.float64) / 1e9
    traces = []
    for k, (result, tolerance) in enumerate(zip(results, tolerances)):
        i = int(i_max[k])
        row_rms, row_range, max_err = float(rms[k]), float(ref_range[k]), float(abs_err[k, i])
        nrms = row_rms / row_range if row_range > 0.0 else None
        result.update({
            'n_compared': int(len(t_ref)),
            'rms': _finite_or_none(row_rms),
            'max_abs_error': _finite_or_none(max_err),
            't_max_error_s': float(t_ref[i]) / 1e9,
            'mean_error': _finite_or_none(mean[k]),
            'nrms': None if nrms is None else _finite_or_none(nrms),
            'ref_range': _finite_or_none(row_range),
        })
        failed = result['failed']
        if not (max_err <= tolerance.atol):
            checks = (('rms', row_rms, tolerance.rms), ('max', max_err, tolerance.max),
                      ('nrms', nrms, tolerance.nrms))
            for key, value, limit in checks:
                if limit is None or value is None:
                    continue
                if not value <= limit:  # also catches NaN
                    failed.append(key)
        result['verdict'] = PASS if not failed else FAIL
        traces.append({'t_ref_s': t_ref_s, 'reference': v_ref[k], 'replay': v_on_ref[k],
                       'error': err[k]})
    return traces


def _compare_together(items):
    """compare_series of signals (reference, replay, tolerance) whose references share one
    time array and whose replays another (the signals of one topic), every value finite:
    interpolated and judged as one (m, n) array. Returns [(result, trace)]."""
    reference, replay, _ = items[0]
    t_rep, t_ref = replay.time_ns, reference.time_ns
    keep = (t_ref >= t_rep[0]) & (t_ref <= t_rep[-1])
    results = [_new_result(ref, tol) for ref, _, tol in items]
    excluded = int(len(t_ref) - np.count_nonzero(keep))
    t_ref = t_ref[keep]
    for result in results:
        result['n_excluded'] = excluded
        if not len(t_ref):
            result['failed'] = ['no_overlap']
    if not len(t_ref):
        return [(result, None) for result in results]
    v_ref = np.stack([ref.values for ref, _, _ in items])[:, keep]
    v_rep = np.stack([rep.values for _, rep, _ in items])
    v_on_ref = interpolate_rows(t_rep, v_rep, t_ref)
    traces = _judge(results, [tol for _, _, tol in items], t_ref, v_ref, v_on_ref)
    return list(zip(results, traces))


def interpolate_rows(t_src, v_src, t_dst):
    """interpolate_onto for every row of v_src ((m, len(t_src))): one search for all rows,
    and where the times coincide (an identical time base) no interpolation at all."""
    idx = np.searchsorted(t_src, t_dst)
    exact = np.zeros(len(t_dst), dtype=bool)
    idx_ok = idx < len(t_src)
    exact[idx_ok] = t_src[idx[idx_ok]] == t_dst[idx_ok]
    if exact.all():
        return v_src[:, idx]
    x, xp = t_dst.astype(np.float64), t_src.astype(np.float64)
    out = np.stack([np.interp(x, xp, row) for row in v_src])
    out[:, exact] = v_src[:, idx[exact]]
    return out


def compare_topics(reference_series, replay_series, tolerances):
    """Compare every reference signal not skipped by the tolerances.

    reference_series, replay_series: {full name: Series}. Returns (results list sorted by
    name, {name: trace} for plotting).
    """
    chosen, together = [], {}      # together: indices of chosen by (reference, replay) times
    for name in sorted(reference_series):
        tol = tolerances.lookup(name)
        if tol.skip:
            continue
        reference, replay = reference_series[name], replay_series.get(name)
        finite = len(reference.values) and np.isfinite(reference.values).all()
        if not finite and not np.any(np.isfinite(reference.values)) and (
                replay is None or not np.any(np.isfinite(replay.values))):
            continue   # not a value on either side (e.g. NaN = not modelled by design)
        if finite and replay is not None and len(replay.values) and \
                np.isfinite(replay.values).all():
            together.setdefault((id(reference.time_ns), id(replay.time_ns)), []).append(len(chosen))
        chosen.append((reference, replay, tol))
    compared = [None] * len(chosen)
    for members in together.values():
        for i, done in zip(members, _compare_together([chosen[i] for i in members])):
            compared[i] = done
    results, traces = [], {}
    for i, (reference, replay, tol) in enumerate(chosen):
        result, trace = compared[i] or compare_series(reference, replay, tol)
        results.append(result)
        if trace is not None:
            traces[result['name']] = trace
    return results, traces
