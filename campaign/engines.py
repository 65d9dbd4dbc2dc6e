"""Where trials run: worker processes on this machine (``local``) or Ray tasks (``ray``).

Both call the same :func:`campaign.trial.run_trial` with the same arguments and yield its
results as they finish (in any order; the caller sorts by trial seed). Ray is imported only
by :func:`run_ray`.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from campaign.spec import CampaignSpec
from campaign.trial import TrialResult, run_trial
from common import threads

REPO_ROOT = str(Path(__file__).resolve().parent.parent)
"""On every worker's PYTHONPATH, so a worker imports this checkout's ``campaign``."""


def _worker_env() -> dict[str, str]:
    path = os.environ.get("PYTHONPATH", "")
    paths = [REPO_ROOT, *[p for p in path.split(os.pathsep) if p and p != REPO_ROOT]]
    return {**threads.SINGLE_THREADED, "PYTHONPATH": os.pathsep.join(paths)}


def run_local(
    spec: CampaignSpec, campaign_seed: int, seeds: Sequence[int], workers: int
) -> Iterator[TrialResult]:
    """Trials in ``workers`` fresh (spawned) processes; ``workers = 1`` runs them here, unless
    this process's BLAS was loaded multithreaded (:mod:`common.threads`): then in one
    worker process, so that the rows are the same as every other engine's."""
    if workers <= 1 and threads.in_effect:
        for seed in seeds:
            yield run_trial(spec, campaign_seed, seed)
        return
    os.environ.update(_worker_env())  # inherited by the spawned workers
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=max(1, workers), mp_context=context)
    try:
        futures = [pool.submit(run_trial, spec, campaign_seed, s) for s in seeds]
        for future in as_completed(futures):
            yield future.result()
    finally:  # also on an interrupt: drop the queued trials, let the running ones end
        pool.shutdown(wait=True, cancel_futures=True)


def run_ray(
    spec: CampaignSpec,
    campaign_seed: int,
    seeds: Sequence[int],
    address: str | None,
    workers: int,
) -> Iterator[TrialResult]:
    """Trials as Ray tasks (one CPU each) on the cluster at ``address`` (``host:port`` of a
    ``ray start --head``), or on a local Ray instance of ``workers`` CPUs started here when
    it is None."""
    import ray  # lazy: only this engine needs it

    runtime_env = {"env_vars": _worker_env()}
    local = {} if address else {"num_cpus": workers, "include_dashboard": False}
    ray.init(address=address, runtime_env=runtime_env, log_to_driver=False, **local)
    task = ray.remote(num_cpus=1)(run_trial)
    pending = [task.remote(spec, campaign_seed, s) for s in seeds]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        for ref in pending:
            ray.cancel(ref)
        ray.shutdown()
