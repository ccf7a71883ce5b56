"""`vehicle-sim replay --backend ray`: the batch on a Ray cluster (extra `cluster`).

- An actor per worker CPU (or ``workers``), each a long-lived process that imports the
  pipeline and builds the default model once (compiled kernels loaded, the suspension fit
  done); later bags with the same setup reuse its models (pipeline.cached_model).
- A job is a ReplayJob: paths and options only. Workers open the bags themselves, so the
  bag paths must be readable on every node (a shared file system); nothing big goes through
  the object store, only the report entries come back.
- Worker loss (a node gone, a process killed): the lost actor is replaced by a new one and
  the bag is run again there, up to ``retries`` times; a replay is deterministic, so a retry gives the same
  bytes. A bag whose retries are used up gets an error entry (exit code 2), the batch goes on.
- Results come back as bags finish (on_done), and are returned in input order, so the
  report is the one `--backend local` writes.
"""
import os

from .batch import _crashed
from .errors import one_line
from .pipeline import replay_bag

from vehicle_sim.cli import UsageError     # one line, exit 2 (cli.exit_code_of)


def _ray():
    try:
        import ray
    except ImportError:
        raise UsageError("--backend ray needs Ray: pip install 'vehicle_sim[cluster]' "
                         "(or pip install ray)") from None
    return ray


class _Worker:
    """The actor: replays one bag per call."""

    def __init__(self, warm=True):
        if warm:
            try:
                from .pipeline import DEFAULT_INTEGRATOR, DEFAULT_STEP, DEFAULT_VEHICLE, cached_model
                cached_model(DEFAULT_VEHICLE, DEFAULT_INTEGRATOR, DEFAULT_STEP, None, 0.0,
                             (0.0, 0.0, 0.0))
            except Exception:  # noqa: BLE001 -- a bag's own error will say what is wrong
                pass

    def replay(self, index, job):
        return index, replay_bag(job)


def run_batch_ray(jobs, address=None, workers=None, on_done=None, retries=2, warm=True):
    """Replay every job on Ray; return the report entries in input order.

    address: None starts a local Ray instance (on 127.0.0.1), 'auto' joins the cluster of this node,
    'ray://HOST:PORT' a remote one (ray.init). workers: actors (default: the cluster's CPUs,
    at most one per bag)."""
    ray = _ray()
    jobs = list(jobs)
    results = [None] * len(jobs)
    if not jobs:
        return results
    started = False
    if not ray.is_initialized():
        kwargs = {'include_dashboard': False, 'log_to_driver': False}
        if address:
            kwargs['address'] = address
        else:                   # a local instance: this machine's loopback only
            kwargs['_node_ip_address'] = '127.0.0.1'
        os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')   # no usage reports unless asked
        try:
            ray.init(**kwargs)
        except Exception as err:  # noqa: BLE001 -- no cluster at the address, ...
            raise UsageError(f'--backend ray: cannot {"join " + address if address else "start Ray"}: '
                             f'{one_line(err)}') from None
        started = True
    try:
        cpus = int(ray.cluster_resources().get('CPU', 1))
        n = max(1, min(int(workers or cpus), len(jobs)))
        actor = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(_Worker)
        lost = tuple(getattr(ray.exceptions, name) for name in
                     ('RayActorError', 'ActorUnavailableError', 'ActorDiedError')
                     if hasattr(ray.exceptions, name))
        pool = [actor.remote(warm) for _ in range(n)]
        todo = list(range(len(jobs)))[::-1]          # pop() takes the first job first
        attempts = [0] * len(jobs)
        running = {}                                  # object ref -> (actor, index)

        def submit(a):
            i = todo.pop()
            attempts[i] += 1
            running[a.replay.remote(i, jobs[i])] = (a, i)

        for a in pool:
            if todo:
                submit(a)
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            ref = done[0]
            a, i = running.pop(ref)
            try:
                _, entry = ray.get(ref)
            except lost as err:                 # the worker died: a new one runs the bag again
                try:
                    ray.kill(a, no_restart=True)
                except Exception:  # noqa: BLE001 -- already gone
                    pass
                pool[pool.index(a)] = a = actor.remote(warm)
                if attempts[i] <= retries:
                    todo.append(i)
                    submit(a)
                    continue
                entry = _crashed(jobs[i], err)
            except Exception as err:  # noqa: BLE001 -- e.g. a job that does not unpickle
                entry = _crashed(jobs[i], err)
            results[i] = entry
            if on_done:
                on_done(i, entry)
            if todo:
                submit(a)
        for a in pool:
            ray.kill(a)
    finally:
        if started:
            ray.shutdown()
    return results
