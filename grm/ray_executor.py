"""Pipeline tasks as Ray tasks: a local Ray instance or an existing cluster (`address`).

Every node must see the corpus and the sources at the same paths (a shared
filesystem) and have grm installed: tasks read their inputs and write their
part files themselves, and hand the driver only small summaries. At most a
bounded window of tasks is in flight, so a 100k-episode stage never holds all
its arguments in the object store. A task whose worker dies (killed, out of
memory, node lost) is retried by Ray; a task that raises is not (stages record
per-episode failures themselves, so a raise is a bug that a retry won't fix).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from itertools import islice
from typing import Any

from grm.executor import ExecutorError


def _ray():
    try:
        import ray
    except ImportError as exc:
        raise ExecutorError("--executor ray needs Ray: pip install 'grm[ray]'") from exc
    return ray


class RayExecutor:
    def __init__(
        self,
        address: str | None = None,
        num_cpus: int | None = None,
        cpus_per_task: float = 1.0,
        max_retries: int = 3,
        in_flight_per_cpu: int = 2,
    ):
        if cpus_per_task <= 0:
            raise ValueError(f"--cpus-per-task must be > 0, got {cpus_per_task}")
        if address is not None and num_cpus is not None:
            raise ValueError("--workers sizes a local Ray instance; a cluster at --ray-address has its own CPUs")
        self.address, self.num_cpus, self.cpus_per_task = address, num_cpus, cpus_per_task
        self.max_retries, self.in_flight_per_cpu = max_retries, in_flight_per_cpu
        self._started = False  # whether close() shuts Ray down (not when the caller had connected already)

    def __repr__(self) -> str:
        return f"RayExecutor(address={self.address!r}, cpus_per_task={self.cpus_per_task})"

    def _connect(self):
        ray = _ray()
        if not ray.is_initialized():
            try:
                ray.init(
                    address=self.address, num_cpus=self.num_cpus, include_dashboard=False,
                    logging_level=logging.WARNING, configure_logging=True,
                )  # fmt: skip
            except ConnectionError as exc:
                raise ExecutorError(f"cannot reach the Ray cluster at {self.address!r}: {exc}") from exc
            self._started = True
        return ray

    def run(self, fn: Callable[..., Any], arg_tuples: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
        if not arg_tuples:
            return
        ray = self._connect()
        remote = ray.remote(_call).options(num_cpus=self.cpus_per_task, max_retries=self.max_retries)
        fn_ref = ray.put(fn)  # shipped once, not with every task
        cpus = ray.cluster_resources().get("CPU", 1.0)
        window = max(1, int(self.in_flight_per_cpu * cpus / self.cpus_per_task))
        position: dict[Any, int] = {}
        queued = iter(enumerate(arg_tuples))
        for i, args in islice(queued, window):
            position[remote.remote(fn_ref, *args)] = i
        while position:
            [done], _ = ray.wait(list(position), num_returns=1)
            i = position.pop(done)
            try:
                result = ray.get(done)
            except ray.exceptions.RayTaskError:
                raise  # the task's own exception (also an instance of its class)
            except ray.exceptions.RayError as exc:  # worker or node lost more often than it was retried
                raise ExecutorError(f"task {i} failed on Ray after {self.max_retries} retries: {exc}") from exc
            for j, args in islice(queued, 1):
                position[remote.remote(fn_ref, *args)] = j
            yield i, result

    def close(self) -> None:
        if self._started:
            _ray().shutdown()
            self._started = False


def _call(fn: Callable[..., Any], *args: Any) -> Any:
    """The one remote function: any picklable callable (a function, a builtin, a callable object) runs as a task."""
    return fn(*args)
