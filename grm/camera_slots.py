"""Which of a sample's views fills each camera slot of the authors' format (front, left wrist, right wrist).

The same rule serves the export, training and inference, so a model is asked
as it was taught. `auto`:

- front slot: the first shown view among front, top, side_left, side_right,
  back; with none of those, the first shown view;
- left wrist slot: left_wrist, else wrist, else right_wrist; right wrist slot:
  right_wrist, else wrist, else left_wrist; with no wrist camera at all, the
  first shown view the front slot did not take, else the front slot's view.

So 1 camera fills every slot (what users of the authors' model do today),
front + one wrist puts the wrist in both wrist slots, and of 4 or more cameras
only the three chosen are shown. `front=top,left_wrist=wrist` pins slots to
views; a slot not named, or whose view the sample hides, follows `auto`.
"""

from __future__ import annotations

from grm.authors_prompt import SLOTS
from grm.vocabulary import CANONICAL_VIEWS

FRONT_ORDER = ("front", "top", "side_left", "side_right", "back")
WRIST_ORDER = {"left_wrist": ("left_wrist", "wrist", "right_wrist"),
               "right_wrist": ("right_wrist", "wrist", "left_wrist")}  # fmt: skip


def parse_slots(policy: str) -> dict[str, str]:
    """`auto` or `slot=view,...` as a {slot: view} dict (empty for auto); unknown slots or views raise."""
    if policy.strip() in ("", "auto"):
        return {}
    pinned = {}
    for item in policy.split(","):
        slot, sep, view = (part.strip() for part in item.partition("="))
        if not sep or slot not in SLOTS or view not in CANONICAL_VIEWS:
            raise ValueError(
                f"camera slots {policy!r}: expected 'auto' or SLOT=VIEW,... with SLOT in {', '.join(SLOTS)} "
                f"and VIEW in {', '.join(CANONICAL_VIEWS)}"
            )
        pinned[slot] = view
    return pinned


def slot_views(views: list[str], shown: list[bool], policy: str = "auto") -> tuple[str, str, str]:
    """The view shown in each slot (front, left wrist, right wrist), chosen among the views the sample shows."""
    visible = [v for v, keep in zip(views, shown, strict=True) if keep]
    if not visible:
        raise ValueError("a sample must show at least one view")
    pinned = {slot: view for slot, view in parse_slots(policy).items() if view in visible}
    front = pinned.get("front") or next((v for v in FRONT_ORDER if v in visible), visible[0])
    chosen = {"front": front}
    for slot, order in WRIST_ORDER.items():
        rest = next((v for v in visible if v != front), front)
        chosen[slot] = pinned.get(slot) or next((v for v in order if v in visible), rest)
    return chosen["front"], chosen["left_wrist"], chosen["right_wrist"]
