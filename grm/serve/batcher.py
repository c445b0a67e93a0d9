"""Dynamic batching: hops from every request, of every client, gathered into few large model calls.

One queue, one worker. The worker takes the first waiting request, then keeps
taking more until the batch holds `max_batch` hops or `max_wait_ms` have passed,
runs the model in a thread (one call at a time, so the event loop keeps serving)
and hands each request its slice. If the merged call raises, each request is
predicted alone, so a request that breaks the model fails by itself (ModelError,
a 503) and the others still get their answers.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from grm.models.samples import PairSample
from grm.serve.metrics import Metrics


class ModelError(RuntimeError):
    """The model could not answer (the server stays up; the client may retry)."""


@dataclass
class _Request:
    samples: list[PairSample]
    future: asyncio.Future = field(repr=False)


class Batcher:
    def __init__(self, predict: Callable[[list[PairSample]], np.ndarray], max_batch: int, max_wait_ms: float,
                 metrics: Metrics | None = None):  # fmt: skip
        self.predict, self.max_batch, self.max_wait = predict, max_batch, max_wait_ms / 1000
        self.metrics = metrics or Metrics()
        self._queue: asyncio.Queue[_Request | None] = asyncio.Queue()
        self._thread = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="grm-predict")
        self._worker: asyncio.Task | None = None

    def start(self) -> None:
        self._worker = asyncio.get_running_loop().create_task(self._run())

    async def stop(self) -> None:
        """Finish every batch already queued, then stop."""
        worker, self._worker = self._worker, None  # new requests are refused from here on
        if worker is not None:
            await self._queue.put(None)
            await worker
        self._thread.shutdown(wait=True)

    async def submit(self, samples: list[PairSample]) -> np.ndarray:
        """The hops of `samples`, predicted with whatever else is waiting."""
        if not samples:
            return np.zeros(0)
        if self._worker is None:
            raise ModelError("the server is shutting down")
        future = asyncio.get_running_loop().create_future()
        self.metrics.queue_depth += len(samples)
        await self._queue.put(_Request(samples, future))
        return await future

    async def _gather(self, first: _Request) -> tuple[list[_Request], bool]:
        batch, hops = [first], len(first.samples)
        deadline = asyncio.get_running_loop().time() + self.max_wait
        while hops < self.max_batch:
            try:
                item = self._queue.get_nowait()
            except asyncio.QueueEmpty:
                left = deadline - asyncio.get_running_loop().time()
                if left <= 0:
                    break
                try:
                    item = await asyncio.wait_for(self._queue.get(), left)
                except TimeoutError:
                    break
            if item is None:
                return batch, True
            batch.append(item)
            hops += len(item.samples)
        return batch, False

    async def _run(self) -> None:
        stopping = False
        while not stopping:
            first = await self._queue.get()
            if first is None:
                break
            batch, stopping = await self._gather(first)
            self.metrics.queue_depth -= sum(len(r.samples) for r in batch)
            await self._answer([r for r in batch if not r.future.done()])  # a cancelled client is not predicted

    async def _call(self, samples: list[PairSample]) -> np.ndarray:
        loop = asyncio.get_running_loop()
        predicted = np.asarray(await loop.run_in_executor(self._thread, self.predict, samples), dtype=float)
        if predicted.shape != (len(samples),):
            raise ModelError(f"the model gave {predicted.shape} hops for {len(samples)} samples")
        return predicted

    async def _answer(self, batch: list[_Request]) -> None:
        if not batch:
            return
        samples = [s for r in batch for s in r.samples]
        self.metrics.batch_size.observe(len(samples))
        try:
            predicted = await self._call(samples)
        except Exception as exc:  # noqa: BLE001 - any model failure; retried request by request below
            if len(batch) == 1:
                self.metrics.model_errors += 1
                _settle(batch[0].future, exception=ModelError(f"the model failed: {type(exc).__name__}: {exc}"))
                return
            for request in batch:
                await self._answer([request])
            return
        start = 0
        for request in batch:
            _settle(request.future, result=predicted[start : start + len(request.samples)])
            start += len(request.samples)


def _settle(future: asyncio.Future, result=None, exception: BaseException | None = None) -> None:
    if future.done():  # the client went away meanwhile
        return
    if exception is not None:
        future.set_exception(exception)
    else:
        future.set_result(result)
