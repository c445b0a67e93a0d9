"""The frame store's format: picture sizes and the JPEG bytes every stored frame is kept as.

Every JPEG grm writes starts with a comment segment holding the CRC-32 of the
rest of the file, so damage anywhere in it is found before a picture is used
(a JPEG decoder resynchronises after corrupt data and only prints a warning).
"""

from __future__ import annotations

import re
import zlib

import cv2
import numpy as np

from grm.contracts import ContractError

SOI, COM = b"\xff\xd8", b"\xff\xfe"
CRC_TAG = b"grm-crc32 "
_HEADER = len(SOI) + len(COM) + 2 + len(CRC_TAG)  # the CRC's 8 hex digits follow
# Inside entropy-coded data 0xFF is followed only by 0x00 (stuffing) or a restart marker; else a marker begins.
_MARKER_IN_SCAN = re.compile(rb"\xff(?![\x00\xd0-\xd7])")
_AFTER_SCAN = {0xC4, 0xCC, 0xD9, 0xDA, 0xDB, 0xDD, 0xFE, *range(0xE0, 0xF0)}  # DHT DAC EOI SOS DQT DRI COM APPn


class CorruptFrameError(ContractError):
    """Stored JPEG bytes are damaged; the message names the shard, episode and frame."""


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
    """JPEG bytes with grm's CRC comment right after the start marker."""
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    body = data.tobytes()[len(SOI) :]
    comment = CRC_TAG + b"%08x" % zlib.crc32(body)
    return SOI + COM + (len(comment) + 2).to_bytes(2, "big") + comment + body


def jpeg_problem(data: bytes) -> str | None:
    """Why stored JPEG bytes are damaged, or None: by grm's CRC, or for JPEGs without one by their structure."""
    if data[len(SOI) : _HEADER] == COM + (len(CRC_TAG) + 10).to_bytes(2, "big") + CRC_TAG:
        stored, body = data[_HEADER : _HEADER + 8], data[_HEADER + 8 :]
        return None if stored == b"%08x" % zlib.crc32(body) else "its CRC-32 does not match its bytes"
    return _structure_problem(data)


def _structure_problem(data: bytes) -> str | None:
    """Markers from the start to the end-of-image marker, each scan ending at a marker that may follow it."""
    if not data.startswith(SOI):
        return "no JPEG start marker"
    i = len(SOI)
    while i + 2 <= len(data) and data[i] == 0xFF:
        marker = data[i + 1]
        if marker == 0xD9:
            return None if i + 2 == len(data) else f"{len(data) - i - 2} bytes after the end marker"
        if i + 4 > len(data):
            break
        i += 2 + int.from_bytes(data[i + 2 : i + 4], "big")
        if marker == 0xDA:
            found = _MARKER_IN_SCAN.search(data, i)
            if found is None or found.end() >= len(data) or data[found.end()] not in _AFTER_SCAN:
                return f"corrupt image data after byte {i}"
            i = found.start()
    return f"broken segment at byte {i}" if i < len(data) else "no JPEG end marker"


def decode_jpeg(data: bytes) -> np.ndarray:
    """RGB uint8 image of stored JPEG bytes (checked by the frame store when it read them)."""
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise CorruptFrameError(f"undecodable JPEG ({jpeg_problem(data) or 'the decoder refused it'})")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
