"""Where cases run: chunks of cases on a pool of threads in this process (run_chunk,
run_local), on a Dask cluster (run_dask) or as batched worlds on MuJoCo Warp (warp_engine.
run_warp), named in ENGINES; and the process-wide settings
they run under (MuJoCo warnings captured per case, the engine's timer callback paused:
vom_mj.sim.timers)."""

from __future__ import annotations

import collections
import contextlib
import itertools
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

import click
import mujoco

from ...sim import timers
from .cases import _warning, run_case
from .scenarios import scenario_object
from .spec import Sweep
from .warp_engine import run_warp


@contextlib.contextmanager
def _capture_warnings():
    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_warning)
    try:
        with timers.paused():
            yield
    finally:
        mujoco.set_mju_user_warning(old)


def run_chunk(sweep: Sweep, indices: Sequence[int], threads: int = 1,
              path: str = "plugin", pool: ThreadPoolExecutor | None = None) -> list[dict]:
    """Rows of the cases `indices` (in that order), run on `threads` threads (cases that need
    Python callbacks run one at a time: see below)."""
    # Python hooks (mjcb_*) are process-global: while one case has them installed, every
    # other MuJoCo call in the process would run them too, so such sweeps run one case at a
    # time.
    adapter = scenario_object(sweep.scenario)
    hooked = path == "reference" or (hasattr(adapter, "hooked") and adapter.hooked(path))
    with _capture_warnings():
        if hooked or (threads <= 1 and pool is None):
            return [run_case(sweep, i, path) for i in indices]
        if pool is not None:
            return list(pool.map(lambda i: run_case(sweep, i, path), indices))
        with ThreadPoolExecutor(threads) as own:
            return list(own.map(lambda i: run_case(sweep, i, path), indices))


def chunks(sweep: Sweep, indices: Iterable[int] | None = None) -> Iterator[list[int]]:
    """The cases `indices` (default: all, in order) in groups of sweep.chunk."""
    it = iter(range(sweep.size) if indices is None else indices)
    while batch := list(itertools.islice(it, sweep.chunk)):
        yield batch


def _hooked(sweep: Sweep, path: str) -> bool:
    adapter = scenario_object(sweep.scenario)
    return path == "reference" or (hasattr(adapter, "hooked") and adapter.hooked(path))


def run_local(sweep: Sweep, threads: int = 1, path: str = "plugin",
              indices: Sequence[int] | None = None, ordered: bool = True) -> Iterator[list[dict]]:
    """The cases `indices` (default: all) in this process, on a pool of `threads` threads.

    ordered: rows come chunk by chunk in case order. The cases are queued a chunk ahead, so a
    thread that finishes a case starts the next one at once: no barrier at chunk ends, and one
    case's Python setup overlaps the GIL-free rollouts of others. At most two chunks are in
    flight (memory does not grow with the sweep).
    ordered=False (what run_sweep uses, so every row reaches the journal as its case ends):
    the rows of the cases that have just finished, as soon as they finish (completion order;
    at most two chunks of cases in flight)."""
    todo = range(sweep.size) if indices is None else indices
    if _hooked(sweep, path) or threads <= 1:
        if ordered:
            for idx in chunks(sweep, todo):
                yield run_chunk(sweep, idx, threads=1, path=path)
        else:
            with _capture_warnings():
                for i in todo:
                    yield [run_case(sweep, i, path)]
        return
    pool = ThreadPoolExecutor(threads)
    try:
        with _capture_warnings():
            if ordered:
                pending: collections.deque = collections.deque()
                for idx in chunks(sweep, todo):
                    pending.append([pool.submit(run_case, sweep, i, path) for i in idx])
                    if len(pending) > 1:
                        yield [f.result() for f in pending.popleft()]
                while pending:
                    yield [f.result() for f in pending.popleft()]
                return
            rest = iter(todo)
            window = max(2 * sweep.chunk, threads + 1)
            running = {pool.submit(run_case, sweep, i, path)
                       for i in itertools.islice(rest, window)}
            while running:
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for i in itertools.islice(rest, len(done)):
                    running.add(pool.submit(run_case, sweep, i, path))
                yield sorted((f.result() for f in done), key=lambda row: row["case"])
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def run_dask(sweep: Sweep, threads: int = 1, path: str = "plugin", address: str | None = None,
             workers: int = 2, indices: Sequence[int] | None = None,
             ordered: bool = True) -> Iterator[list[dict]]:
    """Chunks of the cases `indices` (default: all) on a Dask cluster (a LocalCluster of
    `workers` processes unless `address` names a scheduler), at most two chunks per worker in
    flight; yielded back in case order, or (ordered=False) each chunk as it finishes."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise click.UsageError("--engine dask needs dask.distributed: pip install "
                               "'vom-mj[cluster]'") from None
    with contextlib.ExitStack() as stack:
        if address:
            client = stack.enter_context(Client(address))
        else:
            cluster = stack.enter_context(LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True,
                dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        nworkers = max(1, len(client.scheduler_info().get("workers", {})) or workers)
        pending = enumerate(chunks(sweep, indices))
        window = as_completed()
        order: dict = {}
        finished: dict[int, list[dict]] = {}

        def submit():
            seq, idx = next(pending, (None, None))
            if idx is None:
                return False
            fut = client.submit(run_chunk, sweep, idx, threads, path, pure=False)
            order[fut.key] = seq
            window.add(fut)
            return True

        for _ in range(2 * nworkers):
            if not submit():
                break
        expect = 0
        for fut in window:
            seq, rows = order.pop(fut.key), fut.result()
            fut.release()
            submit()
            if not ordered:
                yield rows
                continue
            finished[seq] = rows
            while expect in finished:
                yield finished.pop(expect)
                expect += 1


ENGINES = {"local": run_local, "dask": run_dask, "warp": run_warp}
