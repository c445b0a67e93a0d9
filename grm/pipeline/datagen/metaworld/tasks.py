"""The Metaworld tasks grm can generate: task text, paraphrases and sub-task phases.

Metaworld ships no language; the descriptions here are ours. Every task listed
was checked with `python -m grm.pipeline.datagen.metaworld.check_tasks` (see
docs/metaworld.md): the scripted expert succeeds and every phase is detected,
in order, on each checked seed.
"""

from __future__ import annotations

from dataclasses import dataclass

from grm.pipeline.datagen.metaworld.phases import (
    GraspClosing,
    NearTarget,
    ObjectLifted,
    ObjectMoved,
    Phase,
)


@dataclass(frozen=True)
class MetaworldTask:
    env_name: str  # Metaworld v3 environment
    policy: str  # its scripted expert in metaworld.policies
    family: str  # reach | push | pick-place | open | close | press | insert
    text: str  # canonical task description
    paraphrases: tuple[str, ...]
    phases: tuple[Phase, ...]
    grasps: bool = False  # the expert carries the object (an episode can drop it)


def _reach_then(obj: str, action: str, moved: float = 0.01) -> tuple[Phase, ...]:
    return (Phase(f"reach the {obj}", None), Phase(action, ObjectMoved(moved)))


TASKS: dict[str, MetaworldTask] = {
    t.env_name: t
    for t in [
        MetaworldTask(
            "reach-v3", "SawyerReachV3Policy", "reach", "move the gripper to the red target",
            ("reach for the red goal position", "bring the end effector to the target point",
             "put the gripper on the red marker"),
            (Phase("move the gripper to the target", None),),
        ),
        MetaworldTask(
            "push-v3", "SawyerPushV3Policy", "push", "push the puck to the goal",
            ("slide the puck over to the target", "shove the puck onto the goal spot",
             "move the puck to the goal by pushing it"),
            _reach_then("puck", "push the puck to the goal"),
        ),
        MetaworldTask(
            "pick-place-v3", "SawyerPickPlaceV3Policy", "pick-place", "pick up the puck and place it at the goal",
            ("grab the puck and put it on the target", "lift the puck and move it to the goal",
             "carry the puck over to the goal position"),
            (Phase("reach the puck", None), Phase("grasp the puck", GraspClosing(0.8, 0.06)),
             Phase("carry the puck to the goal", ObjectMoved(0.02))),
            grasps=True,
        ),
        MetaworldTask(
            "drawer-open-v3", "SawyerDrawerOpenV3Policy", "open", "open the drawer",
            ("pull the drawer out", "slide the drawer open", "pull the drawer handle to open it"),
            _reach_then("drawer handle", "pull the drawer open"),
        ),
        MetaworldTask(
            "drawer-close-v3", "SawyerDrawerCloseV3Policy", "close", "close the drawer",
            ("push the drawer shut", "slide the drawer closed", "push the open drawer back in"),
            _reach_then("drawer", "push the drawer closed"),
        ),
        MetaworldTask(
            "door-open-v3", "SawyerDoorOpenV3Policy", "open", "open the door",
            ("swing the door open", "pull the door open by its handle", "open the cabinet door"),
            _reach_then("door handle", "swing the door open", moved=0.02),
        ),
        MetaworldTask(
            "window-open-v3", "SawyerWindowOpenV3Policy", "open", "slide the window open",
            ("open the window", "push the window sideways to open it", "slide the window pane open"),
            _reach_then("window handle", "slide the window open"),
        ),
        MetaworldTask(
            "window-close-v3", "SawyerWindowCloseV3Policy", "close", "slide the window closed",
            ("close the window", "push the window shut", "slide the window pane closed"),
            _reach_then("window handle", "slide the window closed"),
        ),
        MetaworldTask(
            "button-press-topdown-v3", "SawyerButtonPressTopdownV3Policy", "press", "press the button from above",
            ("push the button down", "press down on the button", "hit the button from the top"),
            (Phase("move above the button", None), Phase("press the button down", ObjectMoved(0.005))),
        ),
        MetaworldTask(
            "button-press-v3", "SawyerButtonPressV3Policy", "press", "press the button on the wall",
            ("push the button in", "press the button forward", "push the wall button"),
            (Phase("reach the button", None), Phase("press the button in", ObjectMoved(0.005))),
        ),
        MetaworldTask(
            "plate-slide-v3", "SawyerPlateSlideV3Policy", "push", "slide the plate into the goal",
            ("push the plate into the target area", "slide the plate forward into the goal",
             "move the plate to the goal"),
            _reach_then("plate", "slide the plate into the goal"),
        ),
        MetaworldTask(
            "coffee-push-v3", "SawyerCoffeePushV3Policy", "push", "push the mug under the coffee machine",
            ("slide the cup under the coffee maker", "move the mug to the coffee machine",
             "push the coffee cup into place"),
            _reach_then("mug", "push the mug under the machine"),
        ),
        MetaworldTask(
            "peg-insert-side-v3", "SawyerPegInsertionSideV3Policy", "insert", "insert the peg into the hole",
            ("put the peg in the hole from the side", "slide the peg into the hole", "fit the peg into the box hole"),
            (Phase("reach the peg", None), Phase("grasp the peg", GraspClosing(0.8, 0.06)),
             Phase("lift the peg", ObjectLifted(0.02)), Phase("insert the peg into the hole", NearTarget(0.1))),
            grasps=True,
        ),
    ]
}  # fmt: skip


def resolve_tasks(names: list[str]) -> list[MetaworldTask]:
    unknown = [n for n in names if n not in TASKS]
    if unknown:
        raise ValueError(f"unknown Metaworld task(s) {unknown} (valid: {', '.join(TASKS)})")
    return [TASKS[n] for n in names]
