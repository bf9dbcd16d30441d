"""Where the work of a study runs: this process, a local process pool, or a Dask distributed cluster.

:func:`drive` runs tasks through a :class:`Runner`. A finished task may release follow-up tasks (the
next point of a continuation chain), so the work is a set of independent chains. Every task is a pure
function of its argument, so the results do not depend on where or in which order tasks run:

- :class:`SerialRunner`: in this process, one task at a time (``--workers 1``);
- :class:`PoolRunner`: ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start method
  (safe next to threads), ``--workers N`` processes (default: every core this process may use);
- :class:`DaskRunner`: ``dask.distributed.Client(address)`` (``--scheduler tcp://host:port``); the workers
  need this package installed (the configuration travels inside the tasks, no shared files needed).

At most ``window`` tasks are in flight, so an interrupted study has little half-done work and results
stream back in submission order as far as the cluster allows.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import re
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol

Task = Any
Result = Any
ADDRESS = re.compile(r"^(?:(?:tcp|tls|ws|wss|ucx)://)?(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):\d{1,5}$")


class ParallelError(RuntimeError):
    """A task failed in a worker (one line)."""


class SchedulerError(ParallelError):
    """``--scheduler`` or ``--workers`` is unusable: a user mistake (one line)."""


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class Runner(Protocol):
    capacity: int
    description: str

    def submit(self, fn: Callable[[Task], Result], task: Task) -> Any: ...

    def wait_any(self, handles: set[Any]) -> list[tuple[Any, Result]]: ...

    def close(self) -> None: ...

    def abort(self) -> None: ...


class SerialRunner:
    """Runs each task in this process when it is waited for."""

    capacity = 1
    description = "this process"

    def __init__(self) -> None:
        self._queue: deque[tuple[object, Callable[[Task], Result], Task]] = deque()

    def submit(self, fn: Callable[[Task], Result], task: Task) -> Any:
        handle = object()
        self._queue.append((handle, fn, task))
        return handle

    def wait_any(self, handles: set[Any]) -> list[tuple[Any, Result]]:
        while self._queue:
            handle, fn, task = self._queue.popleft()
            if handle in handles:
                return [(handle, fn(task))]
        raise ParallelError("nothing to wait for")

    def close(self) -> None:
        self._queue.clear()

    def abort(self) -> None:
        self.close()


class PoolRunner:
    """A local pool of ``workers`` processes."""

    def __init__(self, workers: int) -> None:
        self.capacity = workers
        self.description = f"a local pool of {workers} processes"
        self._pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))

    def submit(self, fn: Callable[[Task], Result], task: Task) -> Any:
        return self._pool.submit(fn, task)

    def wait_any(self, handles: set[Any]) -> list[tuple[Any, Result]]:
        done, _ = wait(handles, return_when=FIRST_COMPLETED)
        out = []
        for future in done:
            out.append((future, _result(future)))
        return out

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def abort(self) -> None:
        """Stop now (an interrupt): cancel what has not started and end the worker processes."""
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=5)
        self._pool.shutdown(wait=True, cancel_futures=True)


def _result(future: Future[Any]) -> Result:
    try:
        return future.result()
    except Exception as exc:
        raise ParallelError(f"a task failed in a worker process: {type(exc).__name__}: {exc}") from exc


class DaskRunner:
    """Tasks on a Dask distributed cluster."""

    def __init__(self, address: str, timeout: float = 15.0) -> None:
        check_arguments(None, address)
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - pinned in requirements.txt
            raise SchedulerError(f"--scheduler needs dask.distributed ({exc})") from None
        try:
            self._client = Client(address, timeout=timeout, set_as_default=False)
        except Exception as exc:  # whatever the transport raises: a bad address, a refused connection
            raise SchedulerError(f"--scheduler {address}: cannot connect ({type(exc).__name__}: {exc})") from None
        threads = sum(self._client.nthreads().values()) or 1
        self.capacity = threads
        self.description = f"the Dask cluster at {address} ({threads} worker threads)"
        self._futures: set[Any] = set()
        self._finished: queue.Queue[Any] = queue.Queue()

    def submit(self, fn: Callable[[Task], Result], task: Task) -> Any:
        future = self._client.submit(fn, task, pure=False)
        self._futures.add(future)
        future.add_done_callback(self._finished.put)
        return future

    def wait_any(self, handles: set[Any]) -> list[tuple[Any, Result]]:
        done = [self._finished.get()]  # a done-callback put it there (no default client needed)
        while True:
            try:
                done.append(self._finished.get_nowait())
            except queue.Empty:
                break
        out = []
        for future in done:
            self._futures.discard(future)
            try:
                out.append((future, future.result()))
            except Exception as exc:
                raise ParallelError(f"a task failed on the cluster: {type(exc).__name__}: {exc}") from exc
        return out

    def close(self) -> None:
        self._client.close()

    def abort(self) -> None:
        try:
            self._client.cancel(list(self._futures))
        finally:
            self._client.close()


def check_arguments(workers: int | None, scheduler: str | None) -> None:
    """``--workers`` / ``--scheduler`` usable? (SchedulerError, one line, before any work is done)."""
    if scheduler is not None and not ADDRESS.match(scheduler):
        raise SchedulerError(f"--scheduler {scheduler}: expected an address such as tcp://127.0.0.1:8786")
    if workers is not None and workers < 1:
        raise SchedulerError(f"--workers {workers}: must be >= 1")


def make_runner(workers: int | None, scheduler: str | None, parallel_tasks: int) -> Runner:
    """The runner for ``--workers`` / ``--scheduler``; a study with one runnable task at a time (or
    ``--workers 1``) runs in this process."""
    if scheduler:
        return DaskRunner(scheduler)
    count = default_workers() if workers is None else workers
    if count < 1:
        raise SchedulerError(f"--workers {count}: must be >= 1")
    count = min(count, max(1, parallel_tasks))
    if count == 1:
        return SerialRunner()
    return PoolRunner(count)


def drive(
    runner: Runner,
    fn: Callable[[Task], Result],
    tasks: Iterable[Task],
    on_result: Callable[[Task, Result], Iterable[Task]],
    window: int | None = None,
) -> None:
    """Run ``tasks`` (and the follow-ups ``on_result`` returns) until none is left."""
    ready: deque[Task] = deque(tasks)
    limit = window if window is not None else max(2, 2 * runner.capacity)
    pending: dict[Any, Task] = {}
    try:
        while ready or pending:
            while ready and len(pending) < limit:
                task = ready.popleft()
                pending[runner.submit(fn, task)] = task
            for handle, result in runner.wait_any(set(pending)):
                task = pending.pop(handle)
                ready.extend(on_result(task, result))
    except BaseException:
        runner.abort()
        raise
    runner.close()


def run_into_store(fn: Callable[[Task], Result], tasks: Iterable[Task], store: Any, *, workers: int | None,
                   scheduler: str | None, parallel_tasks: int, progress: Any = None) -> tuple[int, str]:
    """Run independent ``tasks`` (each result has ``rows``) on the runner for ``--workers`` /
    ``--scheduler``, adding every result's rows to ``store`` as it arrives (and counting them on
    ``progress``), then finish the store: (rows computed, where they ran)."""
    runner = make_runner(workers, scheduler, parallel_tasks)
    computed = 0

    def on_result(task: Task, outcome: Any) -> list[Task]:
        nonlocal computed
        store.add(outcome.rows)
        computed += len(outcome.rows)
        if progress is not None:
            progress.update(len(outcome.rows))
        return []

    description = runner.description
    drive(runner, fn, tasks, on_result)
    store.finish()
    return computed, description
