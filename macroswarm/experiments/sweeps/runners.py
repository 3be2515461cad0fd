"""Where batches run: in this process (default) or on a Dask distributed cluster.

A runner takes :class:`~.batching.BatchSpec` work units and yields ``(spec, result, error)``
as each finishes; more units can be submitted while iterating (the sweep resubmits the cells of
a failed batch one by one to find the one that raises).

:class:`DaskRunner` starts a ``LocalCluster`` of ``workers`` processes (one thread each), or
connects to an existing scheduler (``tcp://HOST:PORT``; on SLURM or Kubernetes start one with
dask-jobqueue / dask-kubernetes, see docs/experiments.md). A worker that dies while running a
batch is replaced and the batch redone by the scheduler (up to Dask's
``distributed.scheduler.allowed-failures`` times); an exception raised by a batch comes back as
its ``error``.
"""

from __future__ import annotations

import collections
import os
import queue
import threading
from collections.abc import Iterator
from typing import Any

from .batching import BatchSpec, run_batch
from .grid import ExperimentError

CONNECT_TIMEOUT = 10.0
"""Seconds to reach a scheduler before giving up."""


class LocalRunner:
    """Run the batches in this process: one after another, or ``threads`` at a time.

    Args:
        threads: batches run at once, each in its own thread (JAX releases the interpreter
            while it compiles and runs, so on JAX two threads overlap one batch's XLA
            compilation — single-threaded — with another's compilation or run: on 2 cores the
            compile-bound ``reproduce --quick`` gains most). Results come back as batches
            finish; the datasets are written by the caller's thread. An interrupt leaves the
            running batches to die with the process (their threads are daemons).

    With threads, the next batch to start is the first queued one whose compiled program
    (:attr:`~.batching.BatchSpec.program`) is not being compiled by a running batch: a
    second batch of that program would compile it again at the same time instead of reusing
    it once the first is done (:func:`next_batch`). Results do not depend on the order.

    ``processes=True`` runs the ``threads`` batches at once in as many worker processes
    (started once, ``spawn``), each pinned to its own core when there are enough: XLA's CPU
    runtime spreads one batch over every core it may use, and two batches sharing one
    process's pool got in each other's way. Measured on this 2-core machine (two batches at
    once, steady): the rescue mission 16-17 s per 400-s batch in two threads against 14-15 s
    in two pinned processes, the V 2.9 against 2.7 s per 1000-s batch. A worker keeps its
    compiled programs for the later batches of a group it runs; another worker finds them in
    the persistent compilation cache.
    """

    name = "local"

    def __init__(self, threads: int = 1, *, processes: bool = False) -> None:
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ExperimentError(f"threads = {threads!r}: need an integer >= 1")
        self.threads = threads
        self.processes = bool(processes)
        self._pool: Any = None
        self._running: dict[Any, BatchSpec] = {}
        self._closed = False
        self._queue: collections.deque[BatchSpec] = collections.deque()
        self.on_start: Any = None
        """Called as ``on_start(spec)`` before a batch starts (the progress line)."""

    def submit(self, spec: BatchSpec) -> None:
        self._closed = False
        self._queue.append(spec)

    def results(self) -> Iterator[tuple[BatchSpec, dict | None, BaseException | None]]:
        if self.processes:
            yield from self._in_processes()
            return
        if self.threads == 1:
            while self._queue:
                spec = self._queue.popleft()
                if self.on_start is not None:
                    self.on_start(spec)
                try:
                    res = run_batch(spec)
                except Exception as e:  # reported per batch; KeyboardInterrupt goes up
                    yield spec, None, e
                else:
                    yield spec, res, None
            return
        done: queue.Queue = queue.Queue()
        running = 0
        order = _Order()
        while self._queue or running:
            while self._queue and running < self.threads:
                spec = order.take(self._queue)
                if self.on_start is not None:
                    self.on_start(spec)
                threading.Thread(target=_run_into, args=(spec, done), daemon=True).start()
                running += 1
            while True:  # a timeout keeps the wait interruptible (Ctrl-C, SIGTERM)
                try:
                    item = done.get(timeout=0.2)
                    break
                except queue.Empty:
                    continue
            running -= 1
            order.finished(item[0])
            yield item

    def _in_processes(
        self, order: _Order | None = None
    ) -> Iterator[tuple[BatchSpec, dict | None, BaseException | None]]:
        import concurrent.futures as cf
        import multiprocessing

        if self._pool is None:
            ctx = multiprocessing.get_context("spawn")
            cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
            pin = cores if len(cores) >= self.threads else []
            self._pool = cf.ProcessPoolExecutor(
                self.threads, mp_context=ctx, initializer=_pin, initargs=(ctx.Value("i", 0), pin)
            )
        running: dict[Any, BatchSpec] = {}
        self._running = running  # (what close() terminates if interrupted)
        order = order or _Order()
        while self._queue or running:
            while self._queue and len(running) < self.threads:
                spec = order.take(self._queue)
                if self.on_start is not None:
                    self.on_start(spec)
                running[self._pool.submit(run_batch, spec)] = spec
            done, _ = cf.wait(running, timeout=0.2, return_when=cf.FIRST_COMPLETED)
            for fut in done:  # (the timeout keeps the wait interruptible)
                spec = running.pop(fut)
                order.finished(spec)
                error = fut.exception()
                if isinstance(error, cf.process.BrokenProcessPool):
                    # a worker died (killed, out of memory): the batch is reported, the pool
                    # restarted for the rest
                    pool, self._pool = self._pool, None
                    if self._closed or pool is None:  # closed meanwhile: nothing to redo
                        return
                    pool.shutdown(wait=False, cancel_futures=True)
                    for other in running.values():
                        self._queue.appendleft(other)
                    running.clear()
                    yield spec, None, RuntimeError(f"a worker process died running it: {error}")
                    yield from self._in_processes(order)
                    return
                if error is not None and not isinstance(error, Exception):
                    raise error
                yield spec, (None if error else fut.result()), error

    def close(self) -> None:
        self._queue.clear()
        self._closed = True
        pool, self._pool = self._pool, None
        if pool is not None:
            if any(not f.done() for f in list(self._running)):
                # interrupted (Ctrl-C, SIGTERM): the running batches die with their workers
                procs = list((getattr(pool, "_processes", None) or {}).values())
                for proc in procs:
                    proc.terminate()
                for proc in procs:
                    proc.join(3.0)
                for proc in procs:  # (one still starting up may outlive SIGTERM a while)
                    if proc.is_alive():
                        proc.kill()
                        proc.join(5.0)
                pool.shutdown(wait=False, cancel_futures=True)
            else:
                pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> LocalRunner:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def next_batch(
    todo: collections.deque[BatchSpec], compiling: collections.Counter[str], ready: set[str]
) -> BatchSpec:
    """Take the batch to start next from ``todo``: the first whose program is ready or not
    being compiled (``compiling``), else the first one (no thread is left idle)."""
    for i, spec in enumerate(todo):
        if not spec.program or spec.program in ready or not compiling[spec.program]:
            del todo[i]
            return spec
    return todo.popleft()


class _Order:
    """The programs of the batches started so far, for :func:`next_batch`: those being
    compiled (started, none finished) and those ready (a batch of them finished)."""

    def __init__(self) -> None:
        self.compiling: collections.Counter[str] = collections.Counter()
        self.ready: set[str] = set()

    def take(self, todo: collections.deque[BatchSpec]) -> BatchSpec:
        spec = next_batch(todo, self.compiling, self.ready)
        if spec.program and spec.program not in self.ready:
            self.compiling[spec.program] += 1
        return spec

    def finished(self, spec: BatchSpec) -> None:
        if spec.program:
            self.compiling.pop(spec.program, None)
            self.ready.add(spec.program)


def _pin(counter: Any, cores: list[int]) -> None:
    """A worker process's initializer: take the next core of ``cores`` (none: unpinned)."""
    if not cores:
        return
    with counter.get_lock():
        i = counter.value
        counter.value += 1
    os.sched_setaffinity(0, {cores[i % len(cores)]})


def _run_into(spec: BatchSpec, done: queue.Queue) -> None:
    try:
        done.put((spec, run_batch(spec), None))
    except Exception as e:  # reported per batch
        done.put((spec, None, e))


class DaskRunner:
    """Run the batches on Dask distributed.

    Args:
        workers: start a ``LocalCluster`` of this many worker processes (default 2 when no
            scheduler is given).
        scheduler: address of an existing scheduler, e.g. ``tcp://10.0.0.1:8786``.
        processes: ``LocalCluster`` workers as processes (True) or threads of this process.
        client: an existing ``dask.distributed.Client`` (then neither of the above).
    """

    name = "dask"

    def __init__(
        self,
        workers: int | None = None,
        scheduler: str | None = None,
        *,
        processes: bool = True,
        client: Any = None,
    ) -> None:
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ExperimentError(
                "the Dask runner needs dask.distributed: pip install 'macroswarm[experiments]'"
            ) from None
        if workers is not None and scheduler is not None:
            raise ExperimentError("give either --workers N (a local cluster) or --scheduler ADDR")
        if workers is not None and (isinstance(workers, bool) or workers < 1):
            raise ExperimentError(f"--workers {workers}: need at least 1 worker")
        self._cluster = None
        self._own_client = client is None
        if client is not None:
            self.client = client
        elif scheduler is not None:
            try:
                self.client = Client(scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError) as e:
                raise ExperimentError(
                    f"cannot reach the Dask scheduler at {scheduler!r} within "
                    f"{CONNECT_TIMEOUT:g} s ({type(e).__name__}: {e}); check the address "
                    "(tcp://HOST:PORT) and that the scheduler is running"
                ) from None
        else:
            self._cluster = LocalCluster(
                n_workers=workers or 2,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=None,
            )
            self.client = Client(self._cluster)
        self._futures: Any = None
        self._spec: dict[str, BatchSpec] = {}
        self.on_start: Any = None  # (batches start on the workers: not reported)

    def submit(self, spec: BatchSpec) -> None:
        from dask.distributed import as_completed

        fut = self.client.submit(
            run_batch, spec, pure=False, key=f"batch-{spec.hash}-{len(self._spec)}"
        )
        self._spec[fut.key] = spec
        if self._futures is None:
            self._futures = as_completed([fut], with_results=False)
        else:
            self._futures.add(fut)

    def results(self) -> Iterator[tuple[BatchSpec, dict | None, BaseException | None]]:
        if self._futures is None:
            return
        for fut in self._futures:
            spec = self._spec.pop(fut.key)
            try:
                res = fut.result()
            except Exception as e:  # the batch raised (or its worker died too often)
                yield spec, None, e
            else:
                yield spec, res, None
            finally:
                fut.release()

    def close(self) -> None:
        if self._own_client:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()

    def __enter__(self) -> DaskRunner:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


__all__ = ["CONNECT_TIMEOUT", "DaskRunner", "LocalRunner"]
