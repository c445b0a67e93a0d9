"""Pictures on the wire: base64 JPEG, PNG or .npy (uint8 HxWx3), decoded, checked and fitted to the model."""

from __future__ import annotations

import base64
import binascii
import io

import cv2
import numpy as np

from grm.models.samples import Pictures
from grm.reward.online import fit_pictures
from grm.vocabulary import CANONICAL_VIEWS

NPY_MAGIC = b"\x93NUMPY"


class BadInput(ValueError):
    """A request the server cannot use: 400 (or `status`) with a message naming `field` and what to fix."""

    def __init__(self, field: str, message: str, status: int = 400):
        super().__init__(f"{field}: {message}")
        self.field, self.message, self.status = field, message, status


def encode_picture(picture: np.ndarray, fmt: str = "npy") -> str:
    """base64 of a picture as .npy (lossless, the default), PNG (lossless) or JPEG (lossy)."""
    if fmt == "npy":
        buffer = io.BytesIO()
        np.save(buffer, np.ascontiguousarray(picture, dtype=np.uint8), allow_pickle=False)
        data = buffer.getvalue()
    else:
        ok, encoded = cv2.imencode(f".{fmt}", cv2.cvtColor(np.asarray(picture, dtype=np.uint8), cv2.COLOR_RGB2BGR))
        if not ok:
            raise ValueError(f"could not encode a {picture.shape} picture as {fmt}")
        data = encoded.tobytes()
    return base64.b64encode(data).decode("ascii")


def load_npy(data: bytes, field: str) -> np.ndarray:
    try:
        array = np.load(io.BytesIO(data), allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise BadInput(field, f"not a readable .npy array ({exc})") from None
    if array.dtype != np.uint8:
        raise BadInput(field, f"pictures must be uint8, got {array.dtype}")
    return array


def decode_picture(value: str, field: str) -> np.ndarray:
    """One RGB picture from base64 JPEG/PNG/.npy; a BadInput naming `field` if it is none of those."""
    try:
        data = base64.b64decode(value, validate=True)
    except (binascii.Error, ValueError):
        raise BadInput(field, "not base64 (send a base64 JPEG, PNG or .npy)") from None
    if data.startswith(NPY_MAGIC):
        return load_npy(data, field)
    picture = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR) if data else None
    if picture is None:
        raise BadInput(field, "not a decodable JPEG, PNG or .npy picture")
    return cv2.cvtColor(picture, cv2.COLOR_BGR2RGB)


def check_views(views: list[str], max_views: int, field: str) -> None:
    unknown = [v for v in views if v not in CANONICAL_VIEWS]
    if unknown:
        raise BadInput(field, f"unknown views {unknown}; use canonical names: {', '.join(CANONICAL_VIEWS)}")
    if not views or len(views) > max_views:
        raise BadInput(field, f"{len(views)} views; the model takes 1 to {max_views}")


def fitted(pictures: dict[str, np.ndarray], views: list[str] | None, image_size: int | None, field: str) -> Pictures:
    try:
        return fit_pictures(pictures, views or [], image_size, field)
    except ValueError as exc:
        raise BadInput(field, str(exc).removeprefix(f"{field}: ")) from None


def decode_pictures(encoded: dict[str, str], views: list[str] | None, image_size: int | None, max_views: int,
                    field: str) -> Pictures:  # fmt: skip
    """{view: picture} from {view: base64}, views checked (the same as `views` when given) and fitted."""
    check_views(list(encoded), max_views, field)
    decoded = {v: decode_picture(value, f"{field}.{v}") for v, value in encoded.items()}
    return fitted(decoded, views, image_size, field)
