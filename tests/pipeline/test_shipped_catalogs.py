"""The catalogs shipped for public sources, each run on a small dataset built with the same keys."""

import numpy as np

from grm.contracts import EPISODES
from grm.corpus import Corpus
from grm.pipeline.ingest.catalog import load_catalog
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.video import FrameReader
from tests.builders import CATALOGS, assert_shows, build_lerobot

STRING = {"dtype": "string", "shape": (1,), "names": None}
FLAG = {"dtype": "bool", "shape": (1,), "names": None}


def ingest_with_catalog(name, source, root, tmp_path):
    catalog = load_catalog(CATALOGS / f"{name}.yaml", {source: root})
    corpus = Corpus(tmp_path / "corpus")
    [result] = ingest(corpus, catalog.sources, IngestOptions(verify="full"))
    return result, {r["source_key"]: r for r in corpus.read(EPISODES).to_pylist()}


def droid_columns(instructions, success):
    return {
        **{key: (lambda i, text=text: text) for key, text in instructions.items()},
        "is_episode_successful": lambda i: np.array([success]),
    }


def test_droid(tmp_path):
    cameras = [
        "observation.images.exterior_1_left",
        "observation.images.exterior_2_left",
        "observation.images.wrist_left",
    ]
    keys = ["language_instruction", "language_instruction_2", "language_instruction_3"]
    texts = [
        ("put the marker in the cup", "place the marker into the mug", ""),
        ("close the laptop", "close the laptop", "shut the computer"),
        ("", "", ""),  # DROID has episodes nobody described
    ]
    episodes = [
        {
            "length": 8 + e,
            "task": t[0] or "unlabeled",
            "columns": droid_columns(dict(zip(keys, t, strict=True)), e != 1),
        }
        for e, t in enumerate(texts)
    ]
    features = {**{k: STRING for k in keys}, "is_episode_successful": FLAG}
    root = build_lerobot(tmp_path / "droid", cameras, episodes, fps=15, extra_features=features)
    result, rows = ingest_with_catalog("droid", "droid", root, tmp_path)
    assert (result.ok, result.quarantined) == (2, 1)
    first, second, third = rows.values()
    assert first["views"] == ["side_left", "side_right", "wrist"]
    assert (first["task"], first["task_variants"]) == ("put the marker in the cup", ["place the marker into the mug"])
    assert (second["task"], second["task_variants"]) == ("close the laptop", ["shut the computer"])
    assert [first["outcome"], second["outcome"]] == ["success", "failure"]
    assert (first["domain"], first["embodiment"]) == ("real", "franka-panda")
    assert third["status"] == "quarantined" and third["error"].startswith("no task text")
    frames = FrameReader(second).read([8, 0])
    assert_shows(frames["side_right"][0], 8, tag=1 * 3 + 1)
    assert_shows(frames["wrist"][1], 0, tag=1 * 3 + 2)


def test_libero(tmp_path):
    cameras = ["observation.images.image", "observation.images.image2"]
    episodes = [{"length": 10, "task": "put the bowl on the plate"}, {"length": 7, "task": "open the top drawer"}]
    root = build_lerobot(tmp_path / "libero", cameras, episodes, fps=10)
    result, rows = ingest_with_catalog("libero", "libero", root, tmp_path)
    assert (result.ok, result.quarantined) == (2, 0)
    assert [r["views"] for r in rows.values()] == [["front", "wrist"]] * 2
    assert [r["task"] for r in rows.values()] == ["put the bowl on the plate", "open the top drawer"]
    assert {(r["outcome"], r["domain"]) for r in rows.values()} == {("success", "sim")}


def test_agibot_world(tmp_path):
    cameras = ["observation.images.head", "observation.images.hand_left", "observation.images.hand_right"]
    episodes = [{"length": 9, "task": "restock the supermarket shelf"}]
    root = build_lerobot(tmp_path / "agibot", cameras, episodes, fps=30)
    result, rows = ingest_with_catalog("agibot-world", "agibot-world", root, tmp_path)
    [row] = rows.values()
    assert result.ok == 1 and row["views"] == ["top", "left_wrist", "right_wrist"] and row["n_frames"] == 9
    assert (row["task"], row["embodiment"], row["fps"]) == ("restock the supermarket shelf", "agibot-g1", 30.0)
