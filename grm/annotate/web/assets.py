"""The Rerun web viewer that ships with the installed rerun-sdk, copied once into a local cache to be served.

The wheel embeds the viewer (`re_viewer.js`, the wasm-bindgen glue, and
`re_viewer_bg.wasm`) in its extension module and only hands it out through its
own HTTP server, so a short-lived subprocess starts that server on a free
loopback port and saves the two files. Recordings and viewer then always come
from the same rerun version.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import rerun

VIEWER_FILES = ("re_viewer.js", "re_viewer_bg.wasm")

_EXTRACT = """
import socket, sys, urllib.request, zipfile
from pathlib import Path
import rerun.web, rerun_bindings
out = Path(sys.argv[1])
archive = rerun.web._packaged_assets_archive_path()
if archive:
    with zipfile.ZipFile(archive) as z:
        for name in sys.argv[2:]:
            (out / name).write_bytes(z.read(next(n for n in z.namelist() if n.endswith(name))))
    sys.exit(0)
with socket.socket() as s:
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
rerun_bindings.start_web_viewer_server(port, assets_archive_path=None)
for name in sys.argv[2:]:
    (out / name).write_bytes(urllib.request.urlopen(f"http://127.0.0.1:{port}/{name}", timeout=60).read())
"""


def cache_dir() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "grm" / f"rerun-web-viewer-{rerun.__version__}"


def viewer_assets(folder: Path | None = None) -> Path:
    """The folder holding the installed rerun-sdk's web viewer files (extracted on first use)."""
    folder = folder or cache_dir()
    if all((folder / name).is_file() for name in VIEWER_FILES):
        return folder
    partial = folder.with_name(folder.name + f".partial-{os.getpid()}")
    partial.mkdir(parents=True, exist_ok=True)
    try:
        subprocess.run([sys.executable, "-c", _EXTRACT, str(partial), *VIEWER_FILES], check=True, timeout=300,
                       capture_output=True)  # fmt: skip
        partial.replace(folder)
    except OSError:  # another server extracted it meanwhile
        if not all((folder / name).is_file() for name in VIEWER_FILES):
            raise
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    return folder
