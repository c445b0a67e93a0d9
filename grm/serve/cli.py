"""`grm serve`: the reward model as an HTTP service (uvicorn)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Annotated

import typer

from grm.cli_options import options
from grm.console import console, exit_on
from grm.serve.config import ServeConfig

RunOpt = Annotated[Path, typer.Option("--run", help="A training run (or model folder) whose GRM to serve.")]


@options(config=ServeConfig)
def serve(run: RunOpt, config: ServeConfig) -> None:
    """Serve the GRM: /progress, Robometer's /evaluate_batch(_npy), RL /sessions, /health, /model_info, /metrics."""
    import uvicorn

    from grm.models.hop_model import load_hop_model
    from grm.serve.app import create_app

    with exit_on(FileNotFoundError, ValueError):
        model = load_hop_model(run)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    console.print(f"serving {run} ({model.kind}) at http://{config.host}:{config.port}/", soft_wrap=True)
    uvicorn.run(create_app(model, config), host=config.host, port=config.port, log_level="warning",
                timeout_graceful_shutdown=30)  # fmt: skip


def register(app: typer.Typer) -> None:
    app.command()(serve)
