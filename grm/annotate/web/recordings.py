"""Each episode's review recording and plotted signals, made on first view and kept under CORPUS/reviews/web/."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

from grm.annotate.review import plotted_signals, review_lanes, write_review
from grm.annotate.signals import episode_signals, signal_columns
from grm.annotations import Decision
from grm.atomic import write_json_atomic
from grm.corpus import Corpus


class Recordings:
    """Made again when the inputs they show change: the latest proposal, the image size, the stride.

    Decisions made on the page are drawn by the page itself, so deciding never waits for a recording.
    """

    def __init__(self, corpus: Corpus, size: int, max_frames: int):
        self.corpus, self.size, self.max_frames = corpus, size, max_frames
        self.folder = corpus.root / "reviews" / "web"
        self._locks: dict[str, threading.Lock] = {}
        self._guard = threading.Lock()

    def _paths(self, episode_id: str) -> tuple[Path, Path]:
        source, key = episode_id.split(":", 1)
        return self.folder / source / f"{key}.rrd", self.folder / source / f"{key}.json"

    def _lock(self, episode_id: str) -> threading.Lock:
        with self._guard:
            return self._locks.setdefault(episode_id, threading.Lock())

    def prepare(self, episode: dict[str, Any], history: list[Decision]) -> tuple[Path, dict[str, Any]]:
        """The recording's path and the signals to plot, made now where missing or out of date."""
        eid = episode["episode_id"]
        proposals = [d.id for d in history if d.status == "proposed"]
        stride = max(1, -(-episode["n_frames"] // self.max_frames))
        made_for = {"proposal": proposals[-1] if proposals else None, "size": self.size, "stride": stride}
        rrd, meta = self._paths(eid)
        with self._lock(eid):
            if rrd.is_file() and meta.is_file():
                stored = json.loads(meta.read_text())
                if stored["made_for"] == made_for:
                    return rrd, stored["signals"]
            signals = episode_signals(episode, signal_columns(self.corpus).get(episode["source"], {}))
            try:
                lanes = review_lanes(episode, history)
            except ValueError:  # the dataset's keyframes do not fit the episode: show the proposal alone
                lanes = review_lanes({**episode, "dataset_keyframes": None}, history)
            lanes.pop("accepted", None)
            partial = rrd.with_suffix(".rrd.partial")
            write_review(partial, episode, signals, lanes, size=self.size, stride=stride, web=True)
            plotted = {name: [round(float(v), 5) for v in values] for name, values in plotted_signals(signals).items()}
            partial.replace(rrd)
            write_json_atomic({"made_for": made_for, "signals": plotted}, meta)
        return rrd, plotted
