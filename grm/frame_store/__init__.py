"""The frame store: JPEG frames keyed by (episode_id, view, frame), one row group per episode.

`grm frames` (grm/pipeline/frames.py) writes it; training, exports and reviews read it through FrameStore.
"""

from grm.frame_store.format import check_size, decode_jpeg, encode_jpeg, target_size
from grm.frame_store.reader import FrameStore

__all__ = ["FrameStore", "check_size", "decode_jpeg", "encode_jpeg", "target_size"]
