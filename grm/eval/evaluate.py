"""Evaluate a HopModel on held-out episodes: VOC per density and method, judgment, robustness to the interval."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.compute as pc

from grm.console import progress_bar
from grm.contracts import EPISODES, KEYFRAMES, STATES
from grm.corpus import Corpus
from grm.eval.baselines import BASELINES, distance_to_goal, random_progress
from grm.eval.config import EvalConfig
from grm.eval.frame_choice import evaluation_frames
from grm.eval.metrics import voc
from grm.eval.perspectives import (
    PERSPECTIVES,
    Curves,
    EpisodeFrames,
    load_episode_frames,
    predict_hops,
    progress_curves,
)
from grm.judgment import (
    LABELS,
    OUTCOME_OF,
    UNDETERMINED,
    judge_episode,
    too_unparsable,
)
from grm.models.hop_model import HopModel

JUDGED_PERSPECTIVE = "fused+consistency"
ROBUSTNESS_METHODS = ("fused", JUDGED_PERSPECTIVE)  # the plain mean has no lag; the checked update has


@dataclass
class EpisodeCase:
    episode: dict[str, Any]
    keyframes: list[int]
    states: list[int] | None


def held_out_cases(corpus: Corpus, config: EvalConfig) -> list[EpisodeCase]:
    """Usable episodes of the split with keyframes (and sampled states when the stage ran), by episode id."""
    episodes = corpus.read(EPISODES)
    episodes = episodes.filter(pc.and_(pc.equal(episodes.column("status"), "ok"),
                                       pc.equal(episodes.column("split"), config.split)))  # fmt: skip
    keyframes = {k["episode_id"]: k["keyframes"] for k in corpus.read(KEYFRAMES).to_pylist() if k["status"] == "ok"}
    states = (
        {s["episode_id"]: s["frames"] for s in corpus.read(STATES).to_pylist() if s["status"] == "ok"}
        if corpus.has(STATES) else {}
    )  # fmt: skip
    cases = [EpisodeCase(e, keyframes[e["episode_id"]], states.get(e["episode_id"]))
             for e in episodes.sort_by("episode_id").to_pylist() if e["episode_id"] in keyframes]  # fmt: skip
    if not cases:
        raise ValueError(f"{corpus.root}: no usable {config.split} episode with keyframes to evaluate")
    return cases[: config.max_episodes] if config.max_episodes else cases


def _read(case: EpisodeCase, image_size: int | None, config: EvalConfig, strides: tuple[int, ...]) -> EpisodeFrames:
    """Every frame the case's evaluation asks for (its densities, then `strides`), decoded in one pass."""
    e = case.episode
    lists = [evaluation_frames(d, e, case.keyframes, case.states, config.stride) for d in config.densities
             if d == "dense" or e["outcome"] in config.voc_outcomes]  # fmt: skip
    lists += [evaluation_frames("dense", e, case.keyframes, case.states, s) for s in strides]
    frames = sorted(set().union(*lists))
    return load_episode_frames(e, frames, image_size, init_frame=case.keyframes[0], no_goal=config.no_goal)


def _curves(model: HopModel, episodes: list[EpisodeFrames], config: EvalConfig) -> list[Curves]:
    hops = predict_hops(model, episodes, config.batch_size)
    curves = [progress_curves(ep.frames, h, config.alpha, config.eps, config.no_goal)
              for ep, h in zip(episodes, hops, strict=True)]  # fmt: skip
    rng = np.random.default_rng(config.seed)
    for curve, ep in zip(curves, episodes, strict=True):
        curve.progress["distance-to-goal"] = distance_to_goal(ep)
        curve.progress["random"] = random_progress(len(curve.frames), rng)
    return curves


def voc_row(case: EpisodeCase, density: str, method: str, curve: Curves, max_unparsable: float) -> dict[str, Any]:
    unparsable, answers = curve.unparsable.get(method, 0), curve.answers.get(method, 0)
    undefined = too_unparsable(unparsable, answers, max_unparsable)
    score = None if undefined else voc(curve.progress[method], np.asarray(curve.frames))
    e = case.episode
    return {"episode_id": e["episode_id"], "source": e["source"], "task": e["task"], "domain": e["domain"],
            "density": density, "method": method, "voc": score, "unparsable": unparsable,
            "answers": answers}  # fmt: skip


def aggregate_voc(rows: list[dict[str, Any]], key: str) -> dict[str, dict[str, Any]]:
    """Mean VOC per (group, density, method); undefined trajectories counted, never scored."""
    groups: dict[tuple, list] = defaultdict(list)
    for r in rows:
        groups[(r[key], r["density"], r["method"])].append(r)
    out: dict[str, dict[str, Any]] = {}
    for (group, density, method), members in sorted(groups.items()):
        defined = [r["voc"] for r in members if r["voc"] is not None]
        out.setdefault(group, {}).setdefault(density, {})[method] = {
            "voc": float(np.mean(defined)) if defined else None, "trajectories": len(members),
            "undefined": len(members) - len(defined), "unparsable": sum(r.get("unparsable", 0) for r in members),
            "answers": sum(r.get("answers", 0) for r in members),
        }  # fmt: skip
    return out


def unparsable_by_method(curves: list[Curves], methods: list[str]) -> dict[str, dict[str, int]]:
    """Over every curve evaluated (every density): the unparsable answers each method read, and all it read."""
    return {m: {"unparsable": sum(c.unparsable.get(m, 0) for c in curves),
                "answers": sum(c.answers.get(m, 0) for c in curves)} for m in methods}  # fmt: skip


def judgment_row(case: EpisodeCase, curve: Curves, config: EvalConfig) -> dict[str, Any]:
    """The episode's verdict from its time-ordered judged curve; `undetermined` past the unparsable share."""
    order = np.argsort(curve.frames)
    unparsable, answers = curve.unparsable[JUDGED_PERSPECTIVE], curve.answers[JUDGED_PERSPECTIVE]
    label = judge_episode(curve.progress[JUDGED_PERSPECTIVE][order], unparsable, answers, config.thresholds,
                          config.max_unparsable)  # fmt: skip
    e = case.episode
    return {"episode_id": e["episode_id"], "task": e["task"], "outcome": e["outcome"], "judged": label,
            "correct": OUTCOME_OF[label] == e["outcome"], "unparsable": unparsable, "answers": answers}  # fmt: skip


def evaluate(corpus: Corpus, model: HopModel, image_size: int | None, config: EvalConfig) -> dict[str, Any]:
    cases = held_out_cases(corpus, config)
    voc_cases = [c for c in cases if c.episode["outcome"] in config.voc_outcomes]
    rng = np.random.default_rng(config.seed)
    robust = {c.episode["episode_id"] for c in voc_cases[:5]}  # the trajectories compared across strides
    rows, dense_curves, evaluated = [], {}, []
    methods = [*PERSPECTIVES, *BASELINES]
    with progress_bar() as progress:
        bar = progress.add_task(
            "evaluate", total=len(cases) + len(config.densities) + 1 + len(config.robustness_strides)
        )
        read = {}
        for c in cases:
            eid = c.episode["episode_id"]
            read[eid] = _read(c, image_size, config, config.robustness_strides if eid in robust else ())
            progress.advance(bar)
        for density in config.densities:
            chosen = cases if density == "dense" else voc_cases
            frames = [evaluation_frames(density, c.episode, c.keyframes, c.states, config.stride) for c in chosen]
            shown = [list(rng.permutation(f)) if config.shuffled else f for f in frames]
            looked_at = [read[c.episode["episode_id"]].at(f) for c, f in zip(chosen, shown, strict=True)]
            for case, curve in zip(chosen, _curves(model, looked_at, config), strict=True):
                evaluated.append(curve)
                if density == "dense":
                    dense_curves[case.episode["episode_id"]] = curve
                if case.episode["outcome"] not in config.voc_outcomes:
                    continue
                rows += [voc_row(case, density, method, curve, config.max_unparsable) for method in methods]
            progress.advance(bar)
        judgments = [judgment_row(case, dense_curves[case.episode["episode_id"]], config)
                     for case in (cases if "dense" in config.densities else [])]  # fmt: skip
        progress.advance(bar)
        reusable = {} if config.shuffled else dense_curves
        robustness = interval_robustness(model, read, voc_cases[:5], config, reusable, progress, bar)
    return {
        "config": asdict(config) | {"thresholds": asdict(config.thresholds)},
        "episodes": len(cases), "voc_episodes": len(voc_cases), "methods": methods, "voc_rows": rows,
        "voc_overall": aggregate_voc([r | {"all": "all"} for r in rows], "all").get("all", {}),
        "voc_by": {key: aggregate_voc(rows, key) for key in ("source", "task", "domain")},
        "judgments": judgments, "judgment": judgment_table(judgments), "robustness": robustness,
        "unparsable": unparsable_by_method(evaluated, methods),
        "curves": dense_curves, "cases": {c.episode["episode_id"]: c.episode for c in cases},
    }  # fmt: skip


def judgment_table(judgments: list[dict[str, Any]]) -> dict[str, Any]:
    """Accuracy and the confusion matrix (true outcome x judged label) per task and overall.

    An undetermined episode has its own column and counts as not correct: a model that cannot answer never
    raises its accuracy by leaving hard episodes out.
    """
    outcomes = ("success", "partial", "failure")

    def table(rows):
        matrix = {o: {j: 0 for j in LABELS} for o in outcomes}
        for r in rows:
            if r["outcome"] in matrix:
                matrix[r["outcome"]][r["judged"]] += 1
        scored = [r for r in rows if r["outcome"] in matrix]
        accuracy = sum(r["correct"] for r in scored) / len(scored) if scored else None
        undetermined = sum(r["judged"] == UNDETERMINED for r in scored)
        return {"accuracy": accuracy, "episodes": len(scored), "undetermined": undetermined, "confusion": matrix}

    by_task = defaultdict(list)
    for r in judgments:
        by_task[r["task"]].append(r)
    return {"overall": table(judgments), "by_task": {t: table(rows) for t, rows in sorted(by_task.items())}}


def interval_robustness(model: HopModel, read: dict[str, EpisodeFrames], cases: list[EpisodeCase],
                        config: EvalConfig, dense_curves: dict[str, Curves], progress,
                        bar) -> dict[str, Any] | None:  # fmt: skip
    """The same trajectories at several strides: how far each curve strays from the finest one (mean |difference|).

    `read` holds the cases' pictures at every stride; `dense_curves` (in time order) stand in for the dense stride.
    """
    if not config.robustness_strides:
        return None
    ids = [c.episode["episode_id"] for c in cases]
    per_stride: dict[int, list[Curves]] = {}
    for stride in config.robustness_strides:
        if stride == config.stride and all(eid in dense_curves for eid in ids):
            per_stride[stride] = [dense_curves[eid] for eid in ids]
        else:
            frames = [evaluation_frames("dense", c.episode, c.keyframes, c.states, stride) for c in cases]
            looked_at = [read[eid].at(f) for eid, f in zip(ids, frames, strict=True)]
            per_stride[stride] = _curves(model, looked_at, config) if cases else []
        progress.advance(bar)
    finest = min(config.robustness_strides)
    out: dict[str, Any] = {"strides": list(config.robustness_strides), "episodes": ids, "divergence": {}}
    for method in ROBUSTNESS_METHODS:
        out["divergence"][method] = {}
        for stride, curves in per_stride.items():
            gaps = []
            for case, curve, reference in zip(cases, curves, per_stride[finest], strict=True):
                grid = np.arange(case.episode["n_frames"])
                a = np.interp(grid, curve.frames, curve.progress[method])
                b = np.interp(grid, reference.frames, reference.progress[method])
                gaps.append(float(np.abs(a - b).mean()))
            out["divergence"][method][str(stride)] = float(np.mean(gaps)) if gaps else None
    out["curves"] = {str(s): [{"frames": c.frames, "progress": c.progress[JUDGED_PERSPECTIVE].tolist()} for c in cs]
                     for s, cs in per_stride.items()}  # fmt: skip
    return out


def load_model_for_eval(run: Path) -> tuple[HopModel, int | None]:
    from grm.models.hop_model import load_hop_model

    model = load_hop_model(run)
    return model, model.image_size
