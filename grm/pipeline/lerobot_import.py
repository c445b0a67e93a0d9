"""Importing lerobot without its torchcodec complaint.

lerobot probes torchcodec at import and logs a page of tracebacks when it finds no
FFmpeg libraries for it; grm decodes with PyAV and never uses torchcodec.
"""

import logging


def quiet_lerobot_import() -> None:
    logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)
