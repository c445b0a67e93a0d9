"""`grm eval voc | judge | report | trap`: how good a trained GRM's progress is, and the reward it makes."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from grm.cli_options import CorpusOpt, Some, options
from grm.console import console, exit_on
from grm.eval.config import EvalConfig
from grm.eval.semantic_trap import TrapConfig
from grm.judgment import JudgmentThresholds

eval_app = typer.Typer(help="Evaluate a trained GRM on held-out episodes (VOC, completion judgment, reports).")
RunOpt = Annotated[Path, typer.Option(help="Trained run directory (or a folder a GRM was saved to).")]
JsonOpt = Annotated[Path | None, typer.Option(help="Also write the full results as JSON here.")]
SEEN = ("split", "stride", "alpha", "no_goal", "max_episodes", "batch_size", "max_unparsable")  # every command's


def _evaluate(corpus: Path, run: Path, config: EvalConfig) -> dict[str, Any]:
    from grm.corpus import Corpus
    from grm.eval.evaluate import evaluate, load_model_for_eval

    model, image_size = load_model_for_eval(run)
    return evaluate(Corpus(corpus), model, image_size, config)


def _errors():
    from grm.contracts import ContractError
    from grm.video import FrameReadError

    return (ContractError, FileNotFoundError, FrameReadError, ValueError)


def _write_json(results: dict[str, Any], path: Path | None) -> None:
    if path is None:
        return
    from grm.eval.report import write_metrics

    write_metrics(results, path)
    console.print(f"wrote {path}")


def _voc_console_table(results: dict[str, Any]) -> Table:
    from grm.eval.frame_choice import DENSITIES

    densities = [d for d in DENSITIES if d in results["voc_overall"]]
    table = Table(title=f"VOC over {results['voc_episodes']} episodes (undefined trajectories in brackets)")
    table.add_column("method")
    for d in densities:
        table.add_column(d, justify="right")
    for method in results["methods"]:
        cells = []
        for d in densities:
            entry = results["voc_overall"][d].get(method)
            value = "n/a" if entry is None or entry["voc"] is None else f"{entry['voc']:.3f}"
            cells.append(value + (f" ({entry['undefined']})" if entry and entry["undefined"] else ""))
        table.add_row(method, *cells)
    return table


def _judgment_console_table(results: dict[str, Any]) -> Table:
    table = Table(title="Completion judgment (eq. 58) against the episodes' outcomes")
    for column in ("task", "episodes", "accuracy", "success -> SE/PSE/FE/undet.", "partial -> ...", "failure -> ..."):
        table.add_column(column)
    rows = [*results["judgment"]["by_task"].items(), ("all", results["judgment"]["overall"])]
    for task, t in rows:
        confusion = ["/".join(str(n) for n in t["confusion"][o].values()) for o in ("success", "partial", "failure")]
        accuracy = "n/a" if t["accuracy"] is None else f"{t['accuracy']:.2f}"
        table.add_row(task, str(t["episodes"]), accuracy, *confusion)
    return table


@eval_app.command()
@options(config=Some(EvalConfig, only=(*SEEN, "eps", "shuffled", "densities", "seed")))
def voc(corpus: CorpusOpt, run: RunOpt, config: EvalConfig, json_out: JsonOpt = None) -> None:
    """VOC of every perspective (and the baselines) on the split's successful episodes, per density."""
    with exit_on(*_errors()):
        results = _evaluate(corpus, run, replace(config, robustness_strides=()))
    console.print(_voc_console_table(results))
    _write_json(results, json_out)


@eval_app.command()
@options(config=Some(EvalConfig, only=SEEN), thresholds=JudgmentThresholds)
def judge(
    corpus: CorpusOpt, run: RunOpt, config: EvalConfig, thresholds: JudgmentThresholds, json_out: JsonOpt = None
) -> None:
    """SE / PSE / FE from the dense fused + consistency progress, against each episode's outcome label."""
    with exit_on(*_errors()):
        config = replace(config, thresholds=thresholds, densities=("dense",), robustness_strides=())
        results = _evaluate(corpus, run, config)
    console.print(_judgment_console_table(results))
    _write_json(results, json_out)


@eval_app.command()
@options(config=EvalConfig)
def report(
    corpus: CorpusOpt, run: RunOpt,
    out: Annotated[Path, typer.Option(help="Report directory (replaced as a whole).")],
    config: EvalConfig,
    plots: Annotated[int, typer.Option(min=0, help="Episodes that get a Hop/Progress PNG.")] = 6,
    recordings: Annotated[int | None, typer.Option(min=0, help="Episodes recorded for Rerun (default all).")] = None,
) -> None:  # fmt: skip
    """Everything: metrics.json, report.md (VOC and judgment tables), PNG plots, a Rerun recording per episode."""
    from grm.corpus import Corpus
    from grm.eval.report import REPORT_KIND, write_report
    from grm.output_dir import earlier_files
    from grm.split_counts import require_split

    with exit_on(*_errors()):
        earlier_files(out, REPORT_KIND)  # refuses a folder it may not replace before the evaluation, not after
        require_split(Corpus(corpus), config.split)
        results = _evaluate(corpus, run, config)
        write_report(results, out, plots=plots, recordings=recordings)
    console.print(_voc_console_table(results))
    console.print(_judgment_console_table(results))
    console.print(f"report: {out / 'report.md'}")


@eval_app.command()
@options(config=TrapConfig)
def trap(
    out: Annotated[Path, typer.Option(help="Directory for trap.json, trap.md and trap.png.")],
    config: TrapConfig,
    seed: Annotated[int, typer.Option(help="Seeds the Q-learning runs.")] = 0,
) -> None:
    """The semantic trap, measured: naive progress increments vs the policy-invariant shaped reward (eq. 14)."""
    from grm.eval.semantic_trap import run_semantic_trap
    from grm.eval.trap_report import write_trap_report

    with exit_on(ValueError):
        results = run_semantic_trap(config, seed)
        write_trap_report(results, out)
    for kind, entry in results["rewards"].items():
        learned, optimal = entry["learned"], entry["optimal"]["reaches_goal"]
        console.print(f"{kind:>11}: optimal policy reaches the goal: {optimal}; learned policies reaching it: "
                      f"{learned['success']:.0%}, stalled at {learned['stalled_at'] or '-'}")  # fmt: skip
    console.print(f"report: {out / 'trap.md'}")


def register(app: typer.Typer) -> None:
    app.add_typer(eval_app, name="eval")
