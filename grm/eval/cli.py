"""`grm eval voc | judge | report | trap`: how good a trained GRM's progress is, and the reward it makes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from grm.cli_options import CorpusOpt
from grm.console import console, exit_on

eval_app = typer.Typer(help="Evaluate a trained GRM on held-out episodes (VOC, completion judgment, reports).")
RunOpt = Annotated[Path, typer.Option(help="Trained run directory (or a folder a GRM was saved to).")]
SplitOpt = Annotated[str, typer.Option(help="Which episodes: train, val or test.")]
StrideOpt = Annotated[int, typer.Option(min=1, help="Dense sampling: every N-th frame (and the last).")]
AlphaOpt = Annotated[float, typer.Option(help="Consistency sensitivity alpha of eq. 10 (the paper: 20 on LIBERO).")]
EpsOpt = Annotated[float, typer.Option(help="Epsilon of eq. 9.")]
NoGoalOpt = Annotated[bool, typer.Option(help="Hide the goal image (models trained with context dropout).")]
ShuffledOpt = Annotated[bool, typer.Option(help="Show frames in a random order (the GVL variant of VOC).")]
MaxEpisodesOpt = Annotated[int | None, typer.Option(min=1, help="Evaluate at most this many episodes.")]
DensitiesOpt = Annotated[str, typer.Option(help="Comma-separated: sparse (keyframes), medium (states), dense.")]
BatchOpt = Annotated[int | None, typer.Option(min=1, help="Hops per model call (default: the model's own).")]
SeedOpt = Annotated[int, typer.Option(help="Seeds the random baseline and the shuffled order.")]
JsonOpt = Annotated[Path | None, typer.Option(help="Also write the full results as JSON here.")]


def _evaluate(corpus: Path, run: Path, **options: Any) -> dict[str, Any]:
    from grm.corpus import Corpus
    from grm.eval.evaluate import EvalConfig, evaluate, load_model_for_eval

    if "densities" in options:
        options["densities"] = tuple(d.strip() for d in options["densities"].split(",") if d.strip())
    config = EvalConfig(**options)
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
def voc(
    corpus: CorpusOpt, run: RunOpt, split: SplitOpt = "test", stride: StrideOpt = 10, alpha: AlphaOpt = 20.0,
    eps: EpsOpt = 1e-3, no_goal: NoGoalOpt = False, shuffled: ShuffledOpt = False,
    densities: DensitiesOpt = "sparse,medium,dense", max_episodes: MaxEpisodesOpt = None, batch_size: BatchOpt = None,
    seed: SeedOpt = 0, json_out: JsonOpt = None,
) -> None:  # fmt: skip
    """VOC of every perspective (and the baselines) on the split's successful episodes, per density."""
    with exit_on(*_errors()):
        results = _evaluate(corpus, run, split=split, stride=stride, alpha=alpha, eps=eps, no_goal=no_goal,
                            shuffled=shuffled, densities=densities, max_episodes=max_episodes, batch_size=batch_size,
                            seed=seed, robustness_strides=())  # fmt: skip
    console.print(_voc_console_table(results))
    _write_json(results, json_out)


@eval_app.command()
def judge(
    corpus: CorpusOpt, run: RunOpt, split: SplitOpt = "test", stride: StrideOpt = 10, alpha: AlphaOpt = 20.0,
    no_goal: NoGoalOpt = False, max_episodes: MaxEpisodesOpt = None, batch_size: BatchOpt = None,
    final: Annotated[float, typer.Option(help="SE needs the final progress above this...")] = 0.8,
    last_third: Annotated[float, typer.Option(help="...and the mean over the last third above this.")] = 0.6,
    partial: Annotated[float, typer.Option(help="Otherwise PSE when the mean over all steps is at least this.")] = 0.4,
    json_out: JsonOpt = None,
) -> None:  # fmt: skip
    """SE / PSE / FE from the dense fused + consistency progress, against each episode's outcome label."""
    from grm.judgment import JudgmentThresholds

    with exit_on(*_errors()):
        thresholds = JudgmentThresholds(final=final, last_third=last_third, partial=partial)
        results = _evaluate(corpus, run, split=split, stride=stride, alpha=alpha, no_goal=no_goal,
                            max_episodes=max_episodes, batch_size=batch_size, thresholds=thresholds,
                            densities="dense", robustness_strides=())  # fmt: skip
    console.print(_judgment_console_table(results))
    _write_json(results, json_out)


@eval_app.command()
def report(
    corpus: CorpusOpt, run: RunOpt,
    out: Annotated[Path, typer.Option(help="Report directory (replaced as a whole).")],
    split: SplitOpt = "test", stride: StrideOpt = 10, alpha: AlphaOpt = 20.0, eps: EpsOpt = 1e-3,
    no_goal: NoGoalOpt = False, shuffled: ShuffledOpt = False, max_episodes: MaxEpisodesOpt = None,
    strides: Annotated[str, typer.Option(help="Comma-separated strides for the interval-robustness check.")] = (
        "10,25,50,100"),
    plots: Annotated[int, typer.Option(min=0, help="Episodes that get a Hop/Progress PNG.")] = 6,
    recordings: Annotated[int | None, typer.Option(min=0, help="Episodes recorded for Rerun (default all).")] = None,
    batch_size: BatchOpt = None, seed: SeedOpt = 0,
) -> None:  # fmt: skip
    """Everything: metrics.json, report.md (VOC and judgment tables), PNG plots, a Rerun recording per episode."""
    from grm.corpus import Corpus
    from grm.eval.report import REPORT_KIND, write_report
    from grm.output_dir import earlier_files
    from grm.split_counts import require_split

    with exit_on(*_errors()):
        earlier_files(out, REPORT_KIND)  # refuses a folder it may not replace before the evaluation, not after
        require_split(Corpus(corpus), split)
        robustness = tuple(int(s) for s in strides.split(",") if s.strip())
        results = _evaluate(corpus, run, split=split, stride=stride, alpha=alpha, eps=eps, no_goal=no_goal,
                            shuffled=shuffled, max_episodes=max_episodes, robustness_strides=robustness,
                            batch_size=batch_size, seed=seed)  # fmt: skip
        write_report(results, out, plots=plots, recordings=recordings)
    console.print(_voc_console_table(results))
    console.print(_judgment_console_table(results))
    console.print(f"report: {out / 'report.md'}")


@eval_app.command()
def trap(
    out: Annotated[Path, typer.Option(help="Directory for trap.json, trap.md and trap.png.")],
    gamma: Annotated[float, typer.Option(help="Discount of the RL problem (and of the shaping term).")] = 0.9,
    seeds: Annotated[int, typer.Option(min=1, help="Independent Q-learning runs per reward.")] = 16,
    episodes: Annotated[int, typer.Option(min=1, help="Q-learning episodes per run.")] = 400,
    seed: SeedOpt = 0,
) -> None:
    """The semantic trap, measured: naive progress increments vs the policy-invariant shaped reward (eq. 14)."""
    from grm.eval.semantic_trap import TrapConfig, run_semantic_trap
    from grm.eval.trap_report import write_trap_report

    with exit_on(ValueError):
        results = run_semantic_trap(TrapConfig(gamma=gamma, seeds=seeds, episodes=episodes), seed)
        write_trap_report(results, out)
    for kind, entry in results["rewards"].items():
        learned, optimal = entry["learned"], entry["optimal"]["reaches_goal"]
        console.print(f"{kind:>11}: optimal policy reaches the goal: {optimal}; learned policies reaching it: "
                      f"{learned['success']:.0%}, stalled at {learned['stalled_at'] or '-'}")  # fmt: skip
    console.print(f"report: {out / 'trap.md'}")


def register(app: typer.Typer) -> None:
    app.add_typer(eval_app, name="eval")
