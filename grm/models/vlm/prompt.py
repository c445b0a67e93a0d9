"""grm's own question template of the VLM GRM (the `grm` prompt format), used identically for training and inference.

Our own wording, in the spirit of the paper's Fig. 11: the task, a START and a
GOAL reference picture (from the first view the sample shows), then BEFORE and
AFTER pictures of every view it shows, named. Hidden views and references are
left out of both the pictures and the text.
"""

from __future__ import annotations

import numpy as np

from grm.models.samples import PairSample
from grm.vocabulary import VIEW_NAMES

SYSTEM = (
    "You judge how a robot's task is going. You compare two moments of the same attempt and say how much the "
    "second one moved the task toward completion."
)
QUESTION = (
    "How much closer to completing the task is AFTER than BEFORE? Count progress as a share of what was left to "
    "do and regress (negative) as a share of what was already done; 0 if nothing changed. "
    "Answer only with <score>+NN%</score>, <score>-NN%</score> or <score>0%</score>."
)


def hop_messages(sample: PairSample) -> tuple[list[dict], list[np.ndarray]]:
    """Chat messages (without the answer) and the pictures in the order their <image> slots appear."""
    content: list[dict] = [{"type": "text", "text": f"Task: {sample.task}\n"}]
    pictures: list[np.ndarray] = []
    references = [(role, label) for role, label in (("init", "START (nothing done yet)"), ("goal", "GOAL (task done)"))
                  if (sample.init_visible if role == "init" else sample.goal_visible)]  # fmt: skip
    reference_view = next(v for v, keep in zip(sample.views, sample.view_mask, strict=True) if keep)
    if references:
        content.append({"type": "text", "text": f"Reference pictures, {VIEW_NAMES[reference_view]}:\n"})
        for role, label in references:
            content += [{"type": "text", "text": f"{label}: "}, {"type": "image"}, {"type": "text", "text": "\n"}]
            pictures.append(sample.images[role][sample.views.index(reference_view)])
    for role, label in (("before", "BEFORE"), ("after", "AFTER")):
        for view, picture in sample.shown(role):
            content += [{"type": "text", "text": f"{label}, {VIEW_NAMES[view]}: "}, {"type": "image"},
                        {"type": "text", "text": "\n"}]  # fmt: skip
            pictures.append(picture)
    content.append({"type": "text", "text": QUESTION})
    return [{"role": "system", "content": SYSTEM}, {"role": "user", "content": content}], pictures
