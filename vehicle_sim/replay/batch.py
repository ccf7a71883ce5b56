"""Run several bags, optionally in worker processes; results come back in input order."""
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed

from .errors import describe_exception
from .pipeline import replay_bag


def expand_bag_args(args):
    """The bag paths of a command line: a plain path as given; ``@FILE`` the paths listed in
    FILE (one a line; blank lines and ``#`` comments skipped; relative paths from FILE's
    directory), recursively; a path with ``*``, ``?`` or ``[`` the sorted paths it matches
    (``**`` spans directories). ValueError (one line) for a list file that cannot be read,
    a pattern that matches nothing, or no bags at all."""
    import glob
    from pathlib import Path
    bags = []

    def add(arg, base, depth=0):
        if arg.startswith('@'):
            if depth > 8:
                raise ValueError(f'{arg}: bag lists nested more than 8 deep')
            path = Path(base, arg[1:]).expanduser()
            try:
                lines = path.read_text().splitlines()
            except (OSError, UnicodeDecodeError) as err:
                raise ValueError(f'cannot read the bag list {path}: {getattr(err, "strerror", None) or err}') from None
            for line in lines:
                line = line.split('#', 1)[0].strip()
                if line:
                    add(line, path.parent, depth + 1)
        elif any(c in arg for c in '*?['):
            matches = sorted(glob.glob(str(Path(base, arg).expanduser()), recursive=True))
            if not matches:
                raise ValueError(f'no bag matches {arg}')
            bags.extend(matches)
        else:
            bags.append(str(Path(base, arg).expanduser()) if base != '' else arg)

    for arg in args:
        add(str(arg), '')
    if not bags:
        raise ValueError('no bags given')
    return bags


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



def run_on_backend(jobs, backend='local', address=None, workers=None, on_done=None):
    """run_batch (backend 'local', ``workers`` processes, default 1) or the Ray backend
    (ray_backend.run_batch_ray, ``workers`` actors, default: the cluster's CPUs). The same
    entries in input order either way; cli.UsageError (one line, exit 2) if Ray cannot be used."""
    if backend == 'ray':
        from .ray_backend import run_batch_ray
        return run_batch_ray(jobs, address=address, workers=workers, on_done=on_done)
    return run_batch(jobs, workers=workers or 1, on_done=on_done)
