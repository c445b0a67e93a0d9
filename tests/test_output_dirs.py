"""Exports and reports replace only what an earlier run of the same command wrote (grm/output_dir.py)."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pyarrow as pa
import pytest

from grm.atomic import write_json_atomic, write_parquet_atomic
from grm.output_dir import MARKER, replace_output
from tests.corpus_builders import labelled_raw_corpus

REPO = Path(__file__).resolve().parents[1]


def grm(*args, umask: int | None = None) -> subprocess.CompletedProcess:
    """The real command in its own process."""
    env = os.environ | {"PYTHONPATH": str(REPO)}
    preexec = None if umask is None else (lambda: os.umask(umask))
    return subprocess.run([sys.executable, "-m", "grm", *map(str, args)], capture_output=True, text=True, env=env,
                          preexec_fn=preexec, timeout=300)  # fmt: skip


def one_error_line(result: subprocess.CompletedProcess) -> str:
    """The command's one error line (progress lines may come before it); exit status 2, no traceback."""
    assert result.returncode == 2, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and result.stderr.rstrip().endswith(errors[0]), result.stderr
    assert "Traceback" not in result.stderr
    return errors[0]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return labelled_raw_corpus(tmp_path_factory.mktemp("outputs"), episodes=4, frames=40)


def test_a_report_refuses_a_folder_holding_other_files(tmp_path):
    (tmp_path / "sandbox" / "mydata").mkdir(parents=True)
    (tmp_path / "sandbox" / "mydata" / "notes.txt").write_text("mine")
    line = one_error_line(grm("eval", "trap", "--out", tmp_path / "sandbox", "--seeds", 1, "--episodes", 5))
    assert str(tmp_path / "sandbox") in line and "--out" in line
    assert (tmp_path / "sandbox" / "mydata" / "notes.txt").read_text() == "mine"
    # the eval report refuses before it evaluates: no corpus or run is needed to see it
    reports = tmp_path / "reports"
    (reports / "stats").mkdir(parents=True)
    (reports / "stats" / "stats.md").write_text("stats")
    line = one_error_line(grm("eval", "report", "-c", tmp_path / "none", "--run", tmp_path / "none", "--out", reports))
    assert str(reports) in line and (reports / "stats" / "stats.md").exists()


def test_a_report_replaces_its_own_earlier_files_and_keeps_the_rest(tmp_path):
    out = tmp_path / "trap"
    assert grm("eval", "trap", "--out", out, "--seeds", 1, "--episodes", 5).returncode == 0
    (out / "my-notes.md").write_text("mine")
    (out / "trap.png").unlink()
    assert grm("eval", "trap", "--out", out, "--seeds", 1, "--episodes", 5).returncode == 0
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "my-notes.md", "trap.json", "trap.md", "trap.png"]
    assert (out / "my-notes.md").read_text() == "mine"


def test_an_output_lists_its_files_and_a_rerun_deletes_only_those_it_no_longer_writes(tmp_path):
    def files(names):
        def write(folder):
            for name in names:
                (folder / name).parent.mkdir(parents=True, exist_ok=True)
                (folder / name).write_text(name)
            return len(names)

        return write

    out = tmp_path / "out"
    assert replace_output(out, "report", files(["a.md", "plots/1.png", "plots/2.png"])) == 3
    (out / "plots" / "mine.txt").write_text("mine")
    replace_output(out, "report", files(["a.md"]))
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == ["a.md", MARKER, "plots", "plots/mine.txt"]
    marker = json.loads((out / MARKER).read_text())
    assert marker["files"] == ["a.md"] and marker["complete"] and marker["result"] == 1
    (out / "b.md").write_text("mine")  # not listed: never overwritten
    with pytest.raises(ValueError, match="b.md was not written by grm report"):
        replace_output(out, "report", files(["a.md", "b.md"]))
    assert (out / "b.md").read_text() == "mine" and (out / "a.md").exists()
    with pytest.raises(ValueError, match="holds a grm report, not a stats"):
        replace_output(out, "stats", files(["a.md"]))


def test_export_keeps_files_it_did_not_write_and_never_replaces_the_other_kind(corpus, tmp_path):
    hf, authors = tmp_path / "hf", tmp_path / "authors"
    assert grm("export", "hf", "-c", corpus.root, "--out", hf).returncode == 0
    (hf / "MY_README.txt").write_text("keep")
    assert grm("export", "hf", "-c", corpus.root, "--out", hf).returncode == 0
    assert (hf / "MY_README.txt").read_text() == "keep"
    before = sorted(p.name for p in hf.iterdir())
    line = one_error_line(grm("export", "authors", "-c", corpus.root, "--out", hf))
    assert "holds a grm export hf" in line and sorted(p.name for p in hf.iterdir()) == before
    assert grm("export", "authors", "-c", corpus.root, "--out", authors).returncode == 0
    images = sorted(authors.rglob("*.jpg"))
    line = one_error_line(grm("export", "hf", "-c", corpus.root, "--out", authors))
    assert "holds a grm export authors" in line and sorted(authors.rglob("*.jpg")) == images


def test_a_killed_export_leaves_the_earlier_one_and_can_be_redone(corpus, tmp_path):
    out = tmp_path / "authors"
    assert grm("export", "authors", "-c", corpus.root, "--out", out).returncode == 0
    (out / "train.json").unlink()  # else the next export is up to date and writes nothing
    earlier = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    build = tmp_path / ".authors.grm-build"
    env = os.environ | {"PYTHONPATH": str(REPO)}
    process = subprocess.Popen([sys.executable, "-m", "grm", "export", "authors", "-c", corpus.root, "--out", out],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 120
    while not any(build.rglob("*.jpg")) and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL, "the export finished before it could be killed"
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == earlier
    assert grm("export", "authors", "-c", corpus.root, "--out", out).returncode == 0
    assert not build.exists() and json.loads((out / MARKER).read_text())["complete"]


def test_an_export_killed_while_moving_in_is_replaced_by_the_next_one(corpus, tmp_path, monkeypatch):
    from grm.pipeline.export import authors

    out = tmp_path / "authors"
    authors.export_authors(corpus, out)
    (out / "train.json").unlink()
    moved = []

    def replace_then_die(src, dst):
        if len(moved) == 3:
            raise KeyboardInterrupt  # stands in for a kill: nothing after it runs
        moved.append(dst)
        os.rename(src, dst)

    monkeypatch.setattr("grm.output_dir.os.replace", replace_then_die)
    with pytest.raises(KeyboardInterrupt):
        authors.export_authors(corpus, out)
    monkeypatch.undo()
    assert not json.loads((out / MARKER).read_text())["complete"]
    counts = authors.export_authors(corpus, out)
    assert json.loads((out / MARKER).read_text())["result"] == counts


def test_published_files_follow_the_umask(corpus, tmp_path):
    previous = os.umask(0o027)
    try:
        write_json_atomic({"a": 1}, tmp_path / "a.json")
        write_parquet_atomic(pa.table({"x": [1]}), tmp_path / "t.parquet")
        replace_output(tmp_path / "report", "report", lambda folder: (folder / "r.md").write_text("r"))
    finally:
        os.umask(previous)
    written = (tmp_path / "a.json", tmp_path / "t.parquet", tmp_path / "report" / "r.md", tmp_path / "report" / MARKER)
    for path in written:
        assert stat.S_IMODE(path.stat().st_mode) == 0o640, path
    assert stat.S_IMODE((tmp_path / "report").stat().st_mode) == 0o750
    assert grm("export", "hf", "-c", corpus.root, "--out", tmp_path / "hf", umask=0o022).returncode == 0
    assert grm("stats", "-c", corpus.root, "--out", tmp_path / "stats", umask=0o022).returncode == 0
    for path in [*(tmp_path / "hf").iterdir(), *(tmp_path / "stats").iterdir()]:
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, path
    assert stat.S_IMODE((tmp_path / "stats").stat().st_mode) == 0o755


def test_compact_weights_follow_the_umask(tmp_path):
    from grm.models.compact import WEIGHTS, CompactConfig, CompactGRM

    previous = os.umask(0o022)
    try:
        CompactGRM(CompactConfig(image_size=16, width=16, layers=1, heads=2)).save_pretrained(tmp_path / "model")
    finally:
        os.umask(previous)
    assert stat.S_IMODE((tmp_path / "model" / WEIGHTS).stat().st_mode) == 0o644


def test_an_output_made_from_the_same_inputs_is_up_to_date(tmp_path):
    from grm.output_dir import up_to_date

    out = tmp_path / "out"
    assert up_to_date(out, "report", {"pairs": "abc"}) is None
    replace_output(out, "report", lambda folder: (folder / "a.md").write_text("a") and 1, {"pairs": "abc"})
    assert up_to_date(out, "report", {"pairs": "abc"})["result"] == 1
    assert up_to_date(out, "report", {"pairs": "abd"}) is None
    (out / "a.md").unlink()
    assert up_to_date(out, "report", {"pairs": "abc"}) is None
