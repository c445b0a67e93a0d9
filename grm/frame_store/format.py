"""The frame store's format: picture sizes and the JPEG bytes every stored frame is kept as."""

from __future__ import annotations

import cv2
import numpy as np


def target_size(height: int, width: int, size: str) -> tuple[int, int]:
    """`HxW` exactly, or N = the longer side at most N pixels (aspect kept, even sides, never upscaled)."""
    if "x" in size:
        h, w = (int(v) for v in size.split("x"))
        return h, w
    scale = min(1.0, int(size) / max(height, width))
    return max(2, round(height * scale / 2) * 2), max(2, round(width * scale / 2) * 2)


def check_size(size: str) -> str:
    parts = size.split("x")
    if not (len(parts) in (1, 2) and all(p.isdigit() and int(p) >= 2 for p in parts)):
        raise ValueError(f"--size takes N (longer side) or HxW in pixels, got {size!r}")
    return size


def encode_jpeg(image: np.ndarray, quality: int) -> bytes:
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return data.tobytes()


def decode_jpeg(data: bytes) -> np.ndarray:
    """RGB uint8 image of stored JPEG bytes."""
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
