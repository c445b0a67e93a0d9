"""A real `grm serve` on a free loopback port, serving a tiny untrained compact GRM (seeded)."""

import socket
import threading
import time

import numpy as np
import pytest
import torch
import uvicorn

from grm.models.compact import CompactConfig, CompactGRM
from grm.serve.app import create_app
from grm.serve.config import ServeConfig

VIEWS = ["front", "wrist"]
SIZE = 32


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def tiny_model() -> CompactGRM:
    torch.manual_seed(0)
    return CompactGRM(CompactConfig(image_size=SIZE, width=16, layers=1, heads=2, dropout=0.0)).eval()


class Running:
    def __init__(self, model, config: ServeConfig):
        self.guard = create_app(model, config)
        self.app = self.guard.app  # the FastAPI app: .state.batcher, .state.sessions
        self.server = uvicorn.Server(uvicorn.Config(self.guard, host="127.0.0.1", port=config.port,
                                                    log_level="warning"))  # fmt: skip
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.url = f"http://127.0.0.1:{config.port}"

    def __enter__(self):
        self.thread.start()
        deadline = time.monotonic() + 20
        while not self.server.started:
            assert time.monotonic() < deadline, "the server did not start"
            time.sleep(0.02)
        return self

    def __exit__(self, *exc):
        self.server.should_exit = True
        self.thread.join(10)


@pytest.fixture(scope="module")
def model():
    return tiny_model()


@pytest.fixture(scope="module")
def server(model):
    config = ServeConfig(port=free_port(), max_batch=64, max_wait_ms=20, max_frames=64, max_request_bytes=2 << 20,
                         max_sessions=16, max_envs=8)  # fmt: skip
    with Running(model, config) as running:
        yield running


def pictures(rng: np.random.Generator, views=VIEWS, size=SIZE) -> dict[str, np.ndarray]:
    return {v: rng.integers(0, 255, (size, size, 3), dtype=np.uint8) for v in views}
