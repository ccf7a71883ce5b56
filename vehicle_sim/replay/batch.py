"""Run several bags, optionally in worker processes; results come back in input order."""
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed

from .errors import describe_exception
from .pipeline import replay_bag


def _context():
    # spawn: each worker starts clean (no inherited threads or locks: forking a process that
    # has run DDS or BLAS threads can deadlock the child); the start-up (~1 s of imports) is
    # small next to a bag's replay, and the results do not depend on it.
    return multiprocessing.get_context('spawn')


def _crashed(job, err):
    return {'input': job.input, 'output': None, 'status': 'error', 'exit_code': 2,
            'error': f'worker process failed: {describe_exception(err)}', 'signals': [],
            'signals_compared': 0, 'signals_failed': 0, 'failed_signals': []}


def run_batch(jobs, workers=1, on_done=None):
    """Replay every job (pipeline.ReplayJob); return the report entries in input order.

    workers > 1 spreads bags over that many processes (never more than there are bags).
    on_done(index, entry) is called in the parent as each bag finishes (any order).
    """
    jobs = list(jobs)
    results = [None] * len(jobs)
    workers = max(1, min(int(workers), len(jobs)))
    if workers == 1:
        for i, job in enumerate(jobs):
            results[i] = replay_bag(job)
            if on_done:
                on_done(i, results[i])
        return results
    with ProcessPoolExecutor(max_workers=workers, mp_context=_context()) as pool:
        futures = {pool.submit(replay_bag, job): i for i, job in enumerate(jobs)}
        for future in as_completed(futures):
            i = futures[future]
            try:
                results[i] = future.result()
            except Exception as err:  # BrokenProcessPool (a worker was killed), pickling
                results[i] = _crashed(jobs[i], err)
            if on_done:
                on_done(i, results[i])
    return results

