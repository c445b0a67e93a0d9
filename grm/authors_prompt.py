"""The Robo-Dopamine authors' GRM prompt format: their text (as data), picture order and answer.

The text, system message, chat template and picture bounds live in
`authors_prompt.json`, reproduced unchanged from github.com/FlagOpen/Robo-Dopamine
(Apache-2.0; the file's `_notice` names the source files and commit). Only the
format is reproduced, none of their code.

Each question shows 8 pictures, in this order: the reference start and end
(front slot), then BEFORE and AFTER for the front, left wrist and right wrist
slots (`PICTURE_ORDER`). Which dataset view fills each slot: `grm/camera_slots.py`.

Their training data puts the task in the text bare; their inference scripts
(`eval/evaluation_grm.py`, `examples/inference.py`) wrap it in backquotes
(`quoted=True`, the `authors-eval` prompt format). Everything else is the same.
"""

from __future__ import annotations

import json
from pathlib import Path

_DATA = json.loads(Path(__file__).with_name("authors_prompt.json").read_text(encoding="utf-8"))

USER_PROMPT: str = _DATA["user_prompt"]
SYSTEM_MESSAGE: str = _DATA["system_message"]
CHAT_TEMPLATE: str = _DATA["chat_template"]  # one `<|im_start|>role\ncontent<|im_end|>\n` per message
MIN_PIXELS: int = _DATA["min_pixels"]
MAX_PIXELS: int = _DATA["max_pixels"]
IMAGE = _DATA["image_placeholder"]
QWEN_IMAGE = "<|vision_start|><|image_pad|><|vision_end|>"  # the processor widens <|image_pad|> to the picture's size

SLOTS = ("front", "left_wrist", "right_wrist")
# (role, slot) of each <image> in the question, in order
PICTURE_ORDER = (("init", "front"), ("goal", "front"), *(("before", s) for s in SLOTS), *(("after", s) for s in SLOTS))


def authors_question(task: str, quoted: bool = False) -> str:
    """The human turn as in their JSON files: the prompt with the task filled in and 8 `<image>` placeholders."""
    return USER_PROMPT.replace(_DATA["task_placeholder"], f"`{task}`" if quoted else task)


def authors_chat(task: str, quoted: bool = False) -> list[dict[str, str]]:
    """System and user messages as their trainer feeds them to CHAT_TEMPLATE (pictures as Qwen vision tokens)."""
    user = authors_question(task, quoted).replace(IMAGE, QWEN_IMAGE)
    return [{"role": "system", "content": SYSTEM_MESSAGE}, {"role": "user", "content": user}]
