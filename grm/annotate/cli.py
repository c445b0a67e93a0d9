"""`grm annotate`: propose, review in Rerun and decide sub-task keyframes (kept in CORPUS/annotations.sqlite)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from grm.annotate.web.config import ServeConfig
from grm.annotations import AnnotationError, AnnotationStore
from grm.cli_options import CorpusOpt, options
from grm.console import console, exit_on, print_error
from grm.contracts import ContractError
from grm.corpus import Corpus
from grm.stages import StaleInputError

annotate_app = typer.Typer(
    help="Sub-task keyframes: propose them, review them in Rerun, accept, correct or reject them. "
    "Every decision is kept (CORPUS/annotations.sqlite); `grm keyframes` uses the accepted ones first."
)
EpisodeArg = Annotated[str, typer.Argument(help="Episode id, e.g. robo-dopamine-example:episode_001.")]
AuthorOpt = Annotated[str | None, typer.Option(help="Who decides [default: $GRM_AUTHOR, else your user name].")]
NoteOpt = Annotated[str, typer.Option(help="Why (kept with the decision).")]
ERRORS = (AnnotationError, ContractError, FileNotFoundError, StaleInputError, ValueError)


@contextmanager
def opened(corpus: Path) -> Iterator[tuple[Corpus, AnnotationStore]]:
    """The corpus and its store; any expected error ends the command with its message."""
    with exit_on(*ERRORS):
        target = Corpus(corpus)
        if not target.root.is_dir():
            raise FileNotFoundError(f"no corpus at {target.root}")
        store = AnnotationStore.of_corpus(target.root)
    try:
        with exit_on(*ERRORS):
            yield target, store
    finally:
        store.close()


def _author(author: str | None) -> str:
    from grm.annotate.workflow import default_author

    return author or default_author()


def _print_decision(prefix: str, d) -> None:
    pairs = ", ".join(f"{k}:{n}" for k, n in zip(d.keyframes, d.names, strict=False))
    console.print(
        f"{prefix} {d.episode_id}: {d.status} by {d.author} (decision {d.id}) - {pairs}, end {d.keyframes[-1]}"
    )


@annotate_app.command()
def propose(
    corpus: CorpusOpt,
    episode: Annotated[list[str] | None, typer.Option(help="Only these episodes (repeatable) [default: all].")] = None,
    min_confidence: Annotated[float, typer.Option(help="Keep boundaries at least this confident (0-1).")] = 0.3,
    max_segments: Annotated[int | None, typer.Option(help="At most this many segments per episode.")] = None,
    again: Annotated[bool, typer.Option(help="Propose again where the current decision is a proposal.")] = False,
    workers: Annotated[int, typer.Option(min=0, help="Processes; 0 = one per CPU core.")] = 0,
) -> None:
    """Propose keyframes (gripper transitions, end-effector pauses, visual change points) where none is accepted."""
    from grm.annotate.workflow import propose_all
    from grm.executor import default_workers

    with opened(corpus) as (target, store):
        made, failed = propose_all(target, store, episode, min_confidence, max_segments, again,
                                   workers or default_workers())  # fmt: skip
    console.print(f"proposed keyframes for {len(made)} episode(s)")
    for eid, why in failed.items():
        console.print(f"[red]no proposal for {eid}[/]: {why}", soft_wrap=True)


@annotate_app.command("import")
def import_(
    corpus: CorpusOpt,
    episode: Annotated[list[str] | None, typer.Argument(help="Episodes [default: every one with keyframes].")] = None,
    file: Annotated[Path | None, typer.Option(help="An annotated_keyframes.json for the one EPISODE given.")] = None,
    author: AuthorOpt = None,
) -> None:
    """Accept keyframes from the authors' annotated_keyframes.json: the ingested ones, or a --file."""
    from grm.annotate.workflow import import_dataset_keyframes, import_keyframes_file

    with opened(corpus) as (target, store):
        if file is not None:
            if not episode or len(episode) != 1:
                raise typer.BadParameter("--file takes exactly one EPISODE")
            _print_decision("imported", import_keyframes_file(target, store, episode[0], file, _author(author)))
            return
        made, skipped = import_dataset_keyframes(target, store, _author(author), episode)
    console.print(f"imported accepted keyframes for {len(made)} episode(s)")
    for eid, why in skipped.items():
        console.print(f"skipped {eid}: {why}", soft_wrap=True)


@annotate_app.command()
def export(corpus: CorpusOpt, out: Annotated[Path, typer.Option(help="Folder for <source>/<key>/*.json.")]) -> None:
    """Write every accepted decision as an annotated_keyframes.json (the authors' format)."""
    from grm.annotate.workflow import export_accepted

    with opened(corpus) as (_, store):
        count = export_accepted(store, out)
    console.print(f"wrote {count} annotated_keyframes.json file(s) under {out}")


@annotate_app.command()
def accept(corpus: CorpusOpt, episode: EpisodeArg, author: AuthorOpt = None, note: NoteOpt = "") -> None:
    """Accept the episode's current keyframes (a proposal, or the dataset's when nothing was decided yet)."""
    from grm.annotate.workflow import keyframes_to_accept, usable_episodes

    with opened(corpus) as (target, store):
        episodes = usable_episodes(target)
        if episode not in episodes:
            raise AnnotationError(f"no usable episode {episode!r} in {target.root}")
        keyframes, names, origin = keyframes_to_accept(episodes[episode], store.head(episode))
        decision = store.record(episode, keyframes, names, "accepted", _author(author), episodes[episode]["n_frames"],
                                note=note, origin=origin)  # fmt: skip
    _print_decision("accepted", decision)


@annotate_app.command("set")
def set_(
    corpus: CorpusOpt,
    episode: EpisodeArg,
    keyframes: Annotated[str, typer.Option(help="Frames K_0,...,K_N, comma-separated, e.g. 0,45,120,200.")],
    names: Annotated[str, typer.Option(help='The N sub-task names, comma-separated, e.g. "reach,grasp,lift".')],
    status: Annotated[str, typer.Option(help="accepted, or needs-review to ask someone else to look.")] = "accepted",
    author: AuthorOpt = None,
    note: NoteOpt = "",
) -> None:
    """Set the episode's keyframes and sub-task names by hand."""
    from grm.annotate.workflow import usable_episodes

    with opened(corpus) as (target, store):
        episodes = usable_episodes(target)
        if episode not in episodes:
            raise AnnotationError(f"no usable episode {episode!r} in {target.root}")
        if status not in ("accepted", "needs-review"):
            raise AnnotationError(f"--status takes accepted or needs-review, got {status!r}")
        try:
            frames = [int(k) for k in keyframes.split(",")]
        except ValueError as exc:
            raise AnnotationError(f"--keyframes must be comma-separated frame numbers, got {keyframes!r}") from exc
        decision = store.record(episode, frames, [n.strip() for n in names.split(",")], status, _author(author),
                                episodes[episode]["n_frames"], note=note)  # fmt: skip
    _print_decision("set", decision)


@annotate_app.command()
def reject(corpus: CorpusOpt, episode: EpisodeArg, note: NoteOpt = "", author: AuthorOpt = None) -> None:
    """Reject the episode's current keyframes (they stay in the history)."""
    from grm.annotate.workflow import usable_episodes

    with opened(corpus) as (target, store):
        head = store.head(episode)
        if head is None:
            raise AnnotationError(f"{episode}: no decision to reject")
        n_frames = usable_episodes(target)[episode]["n_frames"]
        decision = store.record(episode, head.keyframes, head.names, "rejected", _author(author), n_frames,
                                note=note, origin=head.origin)  # fmt: skip
    _print_decision("rejected", decision)


@annotate_app.command()
def history(corpus: CorpusOpt, episode: EpisodeArg) -> None:
    """Every decision ever made about an episode, oldest first."""
    with opened(corpus) as (_, store):
        decisions = store.history(episode)
    table = Table("id", "when (UTC)", "status", "author", "keyframes", "names", "origin", "note", title=episode)
    for d in decisions:
        table.add_row(str(d.id), d.created_at[:19], d.status, d.author, ",".join(map(str, d.keyframes)),
                      ", ".join(d.names), d.origin, d.note)  # fmt: skip
    console.print(table if decisions else f"no decisions about {episode} yet")


@annotate_app.command()
def status(corpus: CorpusOpt) -> None:
    """The review queue: how many episodes are accepted, proposed, need review or are untouched, and by whom."""
    from grm.annotate.workflow import queue_status

    with opened(corpus) as (target, store):
        result = queue_status(target, store)
    console.print(
        f"{result['episodes']} usable episodes: " + ", ".join(f"{s} {n}" for s, n in result["by_status"].items())
    )
    table = Table("author", "current decisions", "episodes", title="By author")
    for row in result["by_author"]:
        table.add_row(row["author"], row["status"], str(row["episodes"]))
    console.print(table)
    if result["next"]:
        console.print("next to review: " + ", ".join(result["next"]), soft_wrap=True)


@annotate_app.command()
def review(
    corpus: CorpusOpt,
    episode: Annotated[str | None, typer.Argument(help="Episode to review [default with --next].")] = None,
    next_: Annotated[bool, typer.Option("--next", help="The first episode of the review queue.")] = False,
    out: Annotated[
        Path | None, typer.Option(help="Recording file [default: CORPUS/reviews/<source>/<key>.rrd].")
    ] = None,
    size: Annotated[int, typer.Option(help="Longer side of the logged images, pixels.")] = 256,
    stride: Annotated[int, typer.Option(min=1, help="Log every STRIDE-th frame of the views.")] = 1,
    spawn: Annotated[bool, typer.Option(help="Open the recording in the Rerun viewer.")] = False,
    serve: Annotated[bool, typer.Option(help="Serve the recording to a browser (Rerun web viewer).")] = False,
) -> None:
    """Write a Rerun recording of an episode: views, signals, proposed/accepted/dataset keyframes and Phi(t)."""
    from grm.annotate.review import review_lanes, write_review
    from grm.annotate.signals import episode_signals, signal_columns
    from grm.annotate.workflow import review_queue, usable_episodes

    if spawn and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print_error("--spawn needs a display (no DISPLAY or WAYLAND_DISPLAY here): use --serve and open the "
                    "printed address in a browser, or `grm annotate serve`")  # fmt: skip
        raise typer.Exit(2)
    with opened(corpus) as (target, store):
        if next_:
            queue = review_queue(target, store)
            if not queue:
                console.print("every usable episode has accepted keyframes")
                return
            episode = queue[0][0]
        episodes = usable_episodes(target)
        if episode not in episodes:
            raise AnnotationError(f"no usable episode {episode!r} in {target.root} (give one, or --next)")
        row = episodes[episode]
        try:
            lanes = review_lanes(row, store.history(episode))
        except ValueError as exc:  # the dataset's keyframes do not fit the episode: review the others
            console.print(f"dataset keyframes not shown: {exc}")
            lanes = review_lanes({**row, "dataset_keyframes": None}, store.history(episode))
        source, key = episode.split(":", 1)
        path = out or target.root / "reviews" / source / f"{key}.rrd"
        signals = episode_signals(row, signal_columns(target).get(row["source"], {}))
        write_review(path, row, signals, lanes, size=size, stride=stride)
    console.print(f"review recording: {path}")
    console.print(
        f"decide with: grm annotate accept -c {corpus} {episode}  |  set ... --keyframes ... --names ...  |  reject"
    )
    if spawn or serve:
        subprocess.Popen([sys.executable, "-m", "rerun", *(["--serve-web"] if serve else []), str(path)])


@annotate_app.command()
def pairs(
    corpus: CorpusOpt,
    sample: Annotated[int, typer.Option(min=1, help="How many random pairs to show.")] = 50,
    seed: Annotated[int, typer.Option(help="Which random pairs.")] = 0,
    out: Annotated[Path | None, typer.Option(help="Recording file [default: CORPUS/reviews/pairs.rrd].")] = None,
) -> None:
    """Write a Rerun recording of random training pairs (all pictures, hop label, masks) to check labels by eye."""
    from grm.annotate.pairs_review import write_pairs_review

    with opened(corpus) as (target, _):
        path, count = write_pairs_review(target, out or target.root / "reviews" / "pairs.rrd", sample, seed)
    console.print(f"{count} pairs in {path}")


@annotate_app.command()
def evaluate(
    corpus: CorpusOpt,
    tolerance: Annotated[
        float, typer.Option(help="A proposal within this many seconds of a true boundary hits.")
    ] = 0.25,
    outcome: Annotated[list[str] | None, typer.Option(help="Episode outcomes to score [default: success].")] = None,
) -> None:
    """Precision and recall of the latest proposals against the keyframes the datasets carry."""
    from grm.annotate.workflow import evaluate_proposals

    with opened(corpus) as (target, store):
        scores = evaluate_proposals(target, store, tolerance, tuple(outcome or ["success"]))
    table = Table(
        "source", "episodes", "precision", "recall", "proposed", "true", title=f"Proposals within {tolerance} s"
    )
    for source, s in scores.items():
        table.add_row(source, str(s["episodes"]), f"{s['precision']:.2f}", f"{s['recall']:.2f}", str(s["proposed"]),
                      str(s["true"]))  # fmt: skip
    console.print(table if scores else "no episode has both a proposal and dataset keyframes")


@annotate_app.command()
@options(config=ServeConfig)
def serve(corpus: CorpusOpt, config: ServeConfig) -> None:
    """Review and correct keyframes in a browser: episode list, embedded Rerun viewer, one key per decision."""
    import uvicorn

    from grm.annotate.web.app import create_app

    with exit_on(*ERRORS):
        web = create_app(corpus, config)
    link = f"http://{config.host}:{config.port}/" + (f"?token={config.token}" if config.token else "")
    console.print(f"reviewing {corpus} at {link}", soft_wrap=True)
    uvicorn.run(web, host=config.host, port=config.port, log_level="warning")


def register(app: typer.Typer) -> None:
    app.add_typer(annotate_app, name="annotate")
