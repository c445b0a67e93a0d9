"""Load and fault test of `grm serve` on loopback, against in-process GRMReward in the same run.

    .venv/bin/python -m bench.serve [--clients 1,8,32,64] [--steps 20]

Each client is one Metaworld-sized episode stream (one env, front+wrist at the
model's 64 px, a goal picture: 3 hops a step) through a server session. Rows:
the batching server, the same server with batching off (max batch 1 hop, no
wait: one model call per request), and in-process GRMReward.step calls (one
process, one env per call). Then the faults: clients killed mid-request, garbage,
a slow client and a model that raises for one task; the run counts 5xx answers
and answers lost or wrong (each checked against an in-process GRMReward).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import socket
import threading
import time

import numpy as np
import psutil
import torch
import uvicorn
from rich.console import Console
from rich.table import Table

from grm.models.compact import CompactConfig, CompactGRM
from grm.reward.online import GRMReward
from grm.serve.app import create_app
from grm.serve.client import AsyncClient, ServeError, encoded
from grm.serve.config import ServeConfig

VIEWS = ["front", "wrist"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(model, **limits):
    config = ServeConfig(port=free_port(), max_sessions=256, **limits)
    guard = create_app(model, config)
    server = uvicorn.Server(uvicorn.Config(guard, host="127.0.0.1", port=config.port, log_level="error"))
    threading.Thread(target=server.run, daemon=True).start()
    while not server.started:
        time.sleep(0.02)
    return server, guard.app, f"http://127.0.0.1:{config.port}"


def streams(n: int, steps: int, size: int) -> list[list[dict]]:
    rng = np.random.default_rng(n)
    return [[{v: rng.integers(0, 255, (size, size, 3), dtype=np.uint8) for v in VIEWS} for _ in range(steps + 2)]
            for _ in range(n)]  # fmt: skip


async def client_run(url: str, frames: list[dict], task: str, latencies: list, codes: list) -> list:
    async with AsyncClient(url, retries=0, timeout=60) as client:
        session = (await client.create_session(views=VIEWS))["id"]
        await client.reset(session, [encoded(frames[1])], task, encoded(frames[0]))
        out = []
        for now in frames[2:]:
            started = time.perf_counter()
            try:
                out.append((await client.step(session, [encoded(now)]))["reward"][0])
                codes.append(200)
            except ServeError as exc:
                codes.append(exc.status)
                out.append(None)
            latencies.append(time.perf_counter() - started)
        await client.delete_session(session)
        return out


def expected(model, frames: list[dict], task: str) -> list[float]:
    local = GRMReward(model)
    local.reset([frames[1]], task, frames[0])
    return [float(local.step([now]).reward[0]) for now in frames[2:]]


def load_row(name, url, app, data, model, proc) -> tuple:
    latencies, codes = [], []
    batches = app.state.batcher.metrics.batch_size
    before = (batches.count, batches.sum, proc.cpu_times())
    started = time.perf_counter()

    async def everyone():
        return await asyncio.gather(*(client_run(url, f, "push the puck", latencies, codes) for f in data))

    answers = asyncio.run(everyone())
    wall = time.perf_counter() - started
    cpu = sum(proc.cpu_times()[:2]) - sum(before[2][:2])
    wrong = sum(a is None or abs(a - w) > 1e-6 for f, got in zip(data, answers, strict=True)
                for a, w in zip(got, expected(model, f, "push the puck"), strict=True))  # fmt: skip
    hops = 3 * len(latencies)
    mean_batch = (batches.sum - before[1]) / max(batches.count - before[0], 1)
    return (name, len(data), hops / wall, np.percentile(latencies, 50) * 1e3, np.percentile(latencies, 99) * 1e3,
            mean_batch, cpu / wall * 100, sum(c >= 500 for c in codes), wrong)  # fmt: skip


def in_process_row(model, data) -> tuple:
    rewards = [GRMReward(model) for _ in data]
    for r, f in zip(rewards, data, strict=True):
        r.reset([f[1]], "push the puck", f[0])
    latencies, started = [], time.perf_counter()
    for t in range(2, len(data[0])):
        for r, f in zip(rewards, data, strict=True):
            one = time.perf_counter()
            r.step([f[t]])
            latencies.append(time.perf_counter() - one)
    wall = time.perf_counter() - started
    return ("in-process", len(data), 3 * len(latencies) / wall, np.percentile(latencies, 50) * 1e3,
            np.percentile(latencies, 99) * 1e3, 3.0, float("nan"), 0, 0)  # fmt: skip


async def faults(url: str, app, model, size: int) -> dict:
    data = streams(8, 6, size)
    latencies, codes = [], []
    honest = [client_run(url, f, "push the puck", latencies, codes) for f in data]

    async def killed():
        for _ in range(4):
            async with AsyncClient(url, timeout=0.001, retries=0) as client:
                with contextlib.suppress(Exception):  # the point is to go away mid-request
                    await client.progress([{"task": "t", "frames": {"front": [encoded(data[0][0])["front"]] * 8}}])

    async def garbage():
        reader, writer = await asyncio.open_connection(*url.removeprefix("http://").split(":"))
        writer.write(b"POST /progress HTTP/1.1\r\nHost: x\r\nContent-Length: 10\r\n\r\n\x00\xff garbage")
        writer.write(b"\r\n\r\nNOT HTTP AT ALL\r\n\r\n")
        await writer.drain()
        await asyncio.sleep(0.5)
        writer.close()

    async def slow():
        reader, writer = await asyncio.open_connection(*url.removeprefix("http://").split(":"))
        writer.write(b"POST /progress HTTP/1.1\r\nHost: x\r\nContent-Length: 100000\r\n\r\n")
        for _ in range(20):  # a byte every 0.1 s, bounded to 2 s
            writer.write(b"{")
            await writer.drain()
            await asyncio.sleep(0.1)
        writer.close()

    async def model_raises():
        async with AsyncClient(url, retries=0) as client:
            try:
                await client.progress([{"task": "boom", "frames": {"front": [encoded(data[0][0])["front"]]}}])
            except ServeError as exc:
                return exc.status

    original = app.state.batcher.predict
    app.state.batcher.predict = lambda s: (_ for _ in ()).throw(RuntimeError("boom")) if any(
        x.task == "boom" for x in s) else original(s)  # fmt: skip
    try:
        results = await asyncio.gather(*honest, killed(), garbage(), slow(), model_raises())
    finally:
        app.state.batcher.predict = original
    answers = results[: len(data)]
    wrong = sum(a is None or abs(a - w) > 1e-6 for f, got in zip(data, answers, strict=True)
                for a, w in zip(got, expected(model, f, "push the puck"), strict=True))  # fmt: skip
    async with AsyncClient(url) as client:
        alive = (await client.health())["status"] == "ok"
    return {"honest 5xx": sum(c >= 500 for c in codes), "lost or wrong": wrong, "model error status": results[-1],
            "server still serving": alive}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", default="1,8,32,64")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--size", type=int, default=64)
    args = parser.parse_args()
    torch.manual_seed(0)
    model = CompactGRM(CompactConfig(image_size=args.size)).eval()
    proc = psutil.Process()
    batching, batching_app, batching_url = start(model, max_batch=256, max_wait_ms=5)
    single, single_app, single_url = start(model, max_batch=1, max_wait_ms=0)
    table = Table("server", "n", "hops/s", "p50 ms", "p99 ms", "mean batch", "CPU %", "5xx", "lost/wrong",
                  title="grm serve on loopback (CPU, compact model)")  # fmt: skip
    for n in (int(c) for c in args.clients.split(",")):
        data = streams(n, args.steps, args.size)
        for row in (
            load_row("batching", batching_url, batching_app, data, model, proc),
            load_row("no batching", single_url, single_app, data, model, proc),
            in_process_row(model, data),
        ):
            table.add_row(*(f"{v:.1f}" if isinstance(v, float) else str(v) for v in row))
    Console().print(table)
    Console().print({"faults": asyncio.run(faults(batching_url, batching_app, model, args.size))})
    batching.should_exit = single.should_exit = True


if __name__ == "__main__":
    main()
