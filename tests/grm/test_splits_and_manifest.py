"""Stable splits, fingerprints and the manifest."""

import json
import os
import subprocess
import sys

import pytest

from grm.fingerprint import fingerprint_tree
from grm.manifest import Manifest, StageRecord
from grm.splits import SplitFractions

ASSIGN = (
    "import json, sys; from grm.splits import SplitFractions; s = SplitFractions(val=0.3, test=0.3); "
    "print(json.dumps([s.assign(f'src:episode_{i:06d}') for i in range(200)] + [s.assign(sys.argv[1])]))"
)


def assigned_in_a_fresh_process(hash_seed: str, extra_id: str) -> list[str]:
    env = {**os.environ, "PYTHONHASHSEED": hash_seed}
    done = subprocess.run([sys.executable, "-c", ASSIGN, extra_id], env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def test_split_depends_only_on_the_id_across_processes_and_hash_seeds():
    # Python's salted hash() would pass a same-process comparison and fail here
    runs = [assigned_in_a_fresh_process(seed, "ünïcode:episode/7") for seed in ("0", "1", "12345")]
    assert runs[0] == runs[1] == runs[2]
    assert runs[0][:4] == ["val", "train", "train", "test"]  # pinned: the sha256 of the id decides, forever
    assert SplitFractions(val=0.3, test=0.3).assign("ünïcode:episode/7") == runs[0][-1]


def test_split_fractions_are_honoured():
    splits = SplitFractions(val=0.1, test=0.2)
    assigned = [splits.assign(f"src:episode_{i:06d}") for i in range(20000)]
    assert assigned.count("val") / 20000 == pytest.approx(0.1, abs=0.01)
    assert assigned.count("test") / 20000 == pytest.approx(0.2, abs=0.01)
    assert SplitFractions(val=0, test=0).assign("anything") == "train"
    with pytest.raises(ValueError, match="must be >= 0 and sum to < 1"):
        SplitFractions(val=0.6, test=0.5)


def test_tree_fingerprint_sees_edits_additions_and_renames(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x.mp4").write_bytes(b"123")
    first = fingerprint_tree(tmp_path)
    assert fingerprint_tree(tmp_path) == first
    (tmp_path / "a" / "x.mp4").write_bytes(b"1234")
    second = fingerprint_tree(tmp_path)
    (tmp_path / "a" / "x.mp4").rename(tmp_path / "a" / "y.mp4")
    third = fingerprint_tree(tmp_path)
    os.utime(tmp_path / "a" / "y.mp4", ns=(0, 0))
    assert len({first, second, third, fingerprint_tree(tmp_path)}) == 4


def test_manifest_round_trip_and_bad_files(tmp_path):
    path = tmp_path / "manifest.json"
    manifest = Manifest.load(path)
    assert manifest.stages == {}
    record = StageRecord({"verify": "full"}, {"src": "abc"}, {"episodes.parquet": "def"}, {"grm": "0.1.0"})
    manifest.record("ingest", record)
    again = Manifest.load(path)
    assert again.stages["ingest"] == record
    assert again.stages["ingest"].same_run({"verify": "full"}, {"src": "abc"}, {"grm": "0.1.0"})
    assert not again.stages["ingest"].same_run({"verify": "header"}, {"src": "abc"}, {"grm": "0.1.0"})
    assert json.loads(path.read_text())["format"] == 1
    path.write_text("{not json")
    with pytest.raises(ValueError, match="unreadable manifest"):
        Manifest.load(path)
