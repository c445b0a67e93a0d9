"""Importing lerobot without its torchcodec complaint, and writing its videos without FFmpeg's chatter.

lerobot probes torchcodec at import and logs a page of tracebacks when it finds no
FFmpeg libraries for it; grm decodes with PyAV and never uses torchcodec.
"""

import logging
from collections.abc import Iterator
from contextlib import contextmanager


def quiet_lerobot_import() -> None:
    logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)


@contextmanager
def quiet_libav() -> Iterator[None]:
    """FFmpeg's log through PyAV, errors only, for as long as the block runs (lerobot's video writes in it).

    lerobot's encoder ends every video with `av.logging.restore_default_callback()`, which hands the log back
    to FFmpeg's own printer at its INFO level, so the episode's concatenation into the chunk file prints
    "Starting second pass: moving the moov atom ..." (one line per camera per episode). Inside the block that
    call leaves PyAV's errors-only logging in place. Errors still reach stderr through Python's logging.
    """
    import av.logging as libav

    restore = libav.restore_default_callback
    libav.set_level(libav.ERROR)
    libav.restore_default_callback = lambda: None  # keep PyAV's errors-only logging
    try:
        yield
    finally:
        libav.restore_default_callback = restore
        # Back to FFmpeg's own printer: PyAV's Python log callback, left installed, deadlocks a frame-threaded
        # decoder that logs from its threads while the main thread frees it holding the GIL (corrupt videos).
        restore()
