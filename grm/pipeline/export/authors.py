"""The authors' training format: per pair, image paths + a question + a `<score>` answer, as JSON.

    OUT/images/<source>/<episode key>/<view>/frame_NNNNNN.jpg   every referenced frame, once
    OUT/<split>.json                                            [{id, image, task, conversations}]

`--format authors` (the default): their exact format, as their data scripts
write it: their prompt text (grm/authors_prompt.py), 8 images in their order
(reference start and end from the front slot, then BEFORE and AFTER for the
front, left wrist and right wrist slots; grm/camera_slots.py maps the pair's
views onto the slots) and one-decimal answers (`<score>+27.1%</score>`). Their
post-processing swaps a sample's two references for another sample's; a grm
pair already names the episode its references come from (reference_episode_id),
so the first two images are that episode's start and goal frames.
`--format grm`: grm's own wording and integer answers, every kept view named,
masked views and references left out. Written beside OUT and moved in over an
earlier authors export (grm/output_dir.py).
"""

from __future__ import annotations

import json
from pathlib import Path

from grm.atomic import write_atomic
from grm.authors_prompt import PICTURE_ORDER, SLOTS, authors_question
from grm.camera_slots import slot_views
from grm.contracts import PAIRS
from grm.corpus import Corpus
from grm.frame_store import FrameStore
from grm.hops import hop_tenths
from grm.manifest import code_versions
from grm.output_dir import replace_output, up_to_date
from grm.score_text import format_score, format_score_tenths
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


def export_authors(corpus: Corpus, out: Path, format: str = "authors", camera_slots: str = "auto") -> dict[str, int]:
    """Write images and one JSON file per split (replacing an earlier export in `out`); returns items per split."""
    if format not in ("authors", "grm"):
        raise ValueError(f"export format {format!r}: expected authors or grm")
    inputs = upstream_fingerprints(corpus, "export") | code_versions("pyarrow")
    inputs |= {"format": format, "camera_slots": camera_slots}
    if (done := up_to_date(out, "export authors", inputs)) is not None:
        return done["result"]
    write = lambda folder: _write_authors(corpus, folder, format, camera_slots)  # noqa: E731
    return replace_output(out, "export authors", write, inputs)


def _authors_item(pair: dict, camera_slots: str) -> tuple[list[str], str, str]:
    """Image paths, question and answer exactly as the authors' data scripts write them."""
    slots = dict(zip(SLOTS, slot_views(pair["views"], pair["view_mask"], camera_slots), strict=True))
    episode = {"init": pair["reference_episode_id"], "goal": pair["reference_episode_id"]}
    frame = {r: pair[f"{r}_frame"] for r in ("init", "goal", "before", "after")}
    image = [
        _image_path(episode.get(role, pair["episode_id"]), slots[slot], frame[role]) for role, slot in PICTURE_ORDER
    ]
    return image, authors_question(pair["task_text"]), format_score_tenths(hop_tenths(pair["hop"]))


def _write_authors(corpus: Corpus, out: Path, format: str, camera_slots: str) -> dict[str, int]:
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
        if format == "authors":
            image, text, answer = _authors_item(pair, camera_slots)
            items.setdefault(pair["split"], []).append(_item(pair, image, text, answer))
            continue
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
        items.setdefault(pair["split"], []).append(_item(pair, image, text, format_score(pair["hop_percent"])))
    for split, rows in items.items():
        write_atomic(out / f"{split}.json", lambda tmp, rows=rows: tmp.write_text(json.dumps(rows, indent=1)))
    return {split: len(rows) for split, rows in items.items()}


def _item(pair: dict, image: list[str], text: str, answer: str) -> dict:
    conversations = [{"from": "human", "value": text}, {"from": "gpt", "value": answer}]
    return {"id": pair["pair_id"], "image": image, "task": pair["task_text"], "conversations": conversations}
