"""The JPEG bytes of each picture of a pair, fetched from the frame store one episode at a time."""

from __future__ import annotations

from collections import OrderedDict

from grm.frame_store.reader import FrameStore


class PairImages:
    """Looks up a pair's pictures; keeps the last few episodes' frames in memory (pairs come grouped)."""

    def __init__(self, store: FrameStore, keep: int = 8):
        self.store, self.keep = store, keep
        self._episodes: OrderedDict[str, dict[tuple[str, int], bytes]] = OrderedDict()

    def _frames(self, episode_id: str) -> dict[tuple[str, int], bytes]:
        if episode_id not in self._episodes:
            self._episodes[episode_id] = self.store.episode(episode_id)
            if len(self._episodes) > self.keep:
                self._episodes.popitem(last=False)
        self._episodes.move_to_end(episode_id)
        return self._episodes[episode_id]

    def role_images(self, pair: dict, role: str) -> list[bytes]:
        """One JPEG per view of the pair (in its view order) for init, goal, before or after."""
        if role in ("init", "goal"):
            frames, frame = self._frames(pair["reference_episode_id"]), pair[f"{role}_frame"]
        else:
            frames, frame = self._frames(pair["episode_id"]), pair[f"{role}_frame"]
        return [frames[(view, frame)] for view in pair["views"]]
