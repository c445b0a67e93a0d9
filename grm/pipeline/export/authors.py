"""The authors' training format: per pair, image paths + a question + a `<score>` answer, as JSON.

    OUT/images/<source>/<episode key>/<view>/frame_NNNNNN.jpg   every referenced frame, once
    OUT/<split>.json                                            [{id, image, task, conversations}]

As in their data, the start and goal references show the first view; BEFORE and
AFTER show every view the pair keeps (a view or reference the pair masks is
left out of both the image list and the question). Written beside OUT and
moved in over an earlier authors export (grm/output_dir.py).
"""

from __future__ import annotations

import json
from pathlib import Path

from grm.atomic import write_atomic
from grm.contracts import PAIRS
from grm.corpus import Corpus
from grm.frame_store import FrameStore
from grm.manifest import code_versions
from grm.output_dir import replace_output, up_to_date
from grm.score_text import format_score
from grm.stages import upstream_fingerprints
from grm.vocabulary import VIEW_NAMES


def question(task: str, reference_view: str, init: bool, goal: bool, views: list[str]) -> str:
    """Our wording; one <image> per picture, in the order of the image list."""
    lines = [f"Task: {task}", ""]
    if init or goal:
        lines.append(f"For scale, the {VIEW_NAMES[reference_view]} at the task's reference points:")
        if init:
            lines.append("- START (nothing done yet): <image>")
        if goal:
            lines.append("- GOAL (task complete): <image>")
        lines.append("")
    lines += [f"BEFORE, {VIEW_NAMES[v]}: <image>" for v in views] + [""]
    lines += [f"AFTER, {VIEW_NAMES[v]}: <image>" for v in views] + [""]
    lines.append(
        "How much closer to completing the task is AFTER than BEFORE? Answer with an integer percent: "
        "progress as a share of what was left to do, regress (negative) as a share of what was already "
        "done, 0 if nothing changed. Reply with only <score>+NN%</score>, <score>-NN%</score> or <score>0%</score>."
    )
    return "\n".join(lines)


def _image_path(episode_id: str, view: str, frame: int) -> str:
    source, key = episode_id.split(":", 1)
    return f"images/{source}/{key}/{view}/frame_{frame:06d}.jpg"


def export_authors(corpus: Corpus, out: Path) -> dict[str, int]:
    """Write images and one JSON file per split (replacing an earlier export in `out`); returns items per split."""
    inputs = upstream_fingerprints(corpus, "export") | code_versions("pyarrow")
    if (done := up_to_date(out, "export authors", inputs)) is not None:
        return done["result"]
    return replace_output(out, "export authors", lambda folder: _write_authors(corpus, folder), inputs)


def _write_authors(corpus: Corpus, out: Path) -> dict[str, int]:
    store = FrameStore(corpus)
    pairs = corpus.read_shards(PAIRS)
    shown = set(pairs.column("episode_id").to_pylist()) | set(pairs.column("reference_episode_id").to_pylist())
    for episode_id in sorted(shown):
        for (view, frame), data in store.episode(episode_id).items():
            path = out / _image_path(episode_id, view, frame)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
    items: dict[str, list] = {}
    for pair in pairs.to_pylist():
        views = [v for v, keep in zip(pair["views"], pair["view_mask"], strict=True) if keep]
        reference = pair["views"][0]
        image = []
        if pair["init_visible"]:
            image.append(_image_path(pair["reference_episode_id"], reference, pair["init_frame"]))
        if pair["goal_visible"]:
            image.append(_image_path(pair["reference_episode_id"], reference, pair["goal_frame"]))
        image += [_image_path(pair["episode_id"], v, pair["before_frame"]) for v in views]
        image += [_image_path(pair["episode_id"], v, pair["after_frame"]) for v in views]
        text = question(pair["task_text"], reference, pair["init_visible"], pair["goal_visible"], views)
        items.setdefault(pair["split"], []).append(
            {
                "id": pair["pair_id"],
                "image": image,
                "task": pair["task_text"],
                "conversations": [
                    {"from": "human", "value": text},
                    {"from": "gpt", "value": format_score(pair["hop_percent"])},
                ],
            }
        )
    for split, rows in items.items():
        write_atomic(out / f"{split}.json", lambda tmp, rows=rows: tmp.write_text(json.dumps(rows, indent=1)))
    return {split: len(rows) for split, rows in items.items()}
