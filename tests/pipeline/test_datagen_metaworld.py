"""Metaworld episodes rendered headless and written with lerobot's writer, then ingested."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

import grm.pipeline.datagen.metaworld.generate as generate_module
import grm.pipeline.datagen.metaworld.staging as staging_module
from grm.contracts import EPISODE_SIDECAR, EPISODES, SIDECAR_PATH
from grm.corpus import Corpus
from grm.pipeline.datagen.metaworld.config import MetaworldConfig
from grm.pipeline.datagen.metaworld.generate import DatagenError, generate
from grm.pipeline.datagen.metaworld.rollout import plan_episodes, rollout
from grm.pipeline.datagen.metaworld.tasks import TASKS
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.ingest.source import SourceSpec
from grm.video import FrameReader

CONFIG = MetaworldConfig(tasks=("pick-place-v3", "drawer-open-v3"), episodes_per_task=3, size=64, seed=7)


def ingest_generated(root, corpus_dir):
    corpus = Corpus(corpus_dir)
    spec = SourceSpec(name="mw", format="lerobot", root=root, domain="sim", embodiment="sawyer")
    ingest(corpus, [spec], IngestOptions())
    return corpus.read(EPISODES).to_pylist()


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    base = tmp_path_factory.mktemp("metaworld")
    report = generate(CONFIG, base / "ds", workers=2)
    assert report.state == "generated" and not report.crashed
    sidecar = EPISODE_SIDECAR.validate(pq.read_table(base / "ds" / SIDECAR_PATH), "sidecar").to_pylist()
    return base, sidecar, ingest_generated(base / "ds", base / "corpus")


def test_modes_cycle_and_outcomes_come_from_the_simulator(generated):
    _, sidecar, rows = generated
    assert [s["generator_task"] for s in sidecar] == ["pick-place-v3"] * 3 + ["drawer-open-v3"] * 3
    modes = [s["generation_mode"].split(":")[0] for s in sidecar]
    assert modes == ["expert", "partial", "failure"] * 2
    for s, row in zip(sidecar, rows, strict=True):
        assert row["outcome"] == s["outcome"]
        if s["generation_mode"] == "expert":
            assert s["final_success"] and s["outcome"] == "success" and s["max_progress"] == 1.0
        else:
            assert not s["final_success"] and s["outcome"] in ("partial", "failure")
            assert (s["outcome"] == "partial") == (s["max_progress"] >= 0.25)


def test_keyframes_are_monotone_named_and_inside_the_episode(generated):
    _, sidecar, rows = generated
    for s, row in zip(sidecar, rows, strict=True):
        segments = row["dataset_keyframes"]
        assert segments == s["keyframes"] and row["keyframes_source"].endswith(SIDECAR_PATH)
        starts = [k["start_frame"] for k in segments]
        assert starts[0] == 0 and starts == sorted(set(starts))
        assert [k["end_frame"] for k in segments] == [*starts[1:], row["n_frames"] - 1]
        names = [p.name for p in TASKS[s["generator_task"]].phases]
        assert [k["name"] for k in segments] == [n for n in names if n in {k["name"] for k in segments}]
        if s["generation_mode"] == "expert":
            assert [k["name"] for k in segments] == names  # the expert goes through every sub-task


def test_ingest_sees_views_tasks_and_paraphrases(generated):
    _, _, rows = generated
    assert {tuple(r["views"]) for r in rows} == {("front", "top", "wrist")}
    assert {r["task"] for r in rows} == {TASKS["pick-place-v3"].text, TASKS["drawer-open-v3"].text}
    first = rows[0]
    assert first["task_variants"] == list(TASKS["pick-place-v3"].paraphrases)
    assert first["fps"] == 80.0 and all(r["status"] == "ok" for r in rows)


def test_corner_camera_is_upright(generated):
    _, _, rows = generated
    image = FrameReader(rows[0]).read([0], views=["front"])["front"][0].astype(int)
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    arm = (r > 100) & (r > 2 * g) & (r > 2 * b)  # the red Sawyer
    table = (r > g) & (g > b) & (r - b > 30) & (g > 0.45 * r) & (r < 220)  # the wooden table top
    rows_of = np.indices(r.shape)[0]
    assert arm.sum() > 50 and table.sum() > 50
    assert rows_of[table].mean() > rows_of[arm].mean() + 5  # the table is below the gripper


def test_same_seed_same_frames(generated, tmp_path):
    base, _, rows = generated
    [plan] = [p for p in plan_episodes(["drawer-open-v3"], 1, ["expert"], 7, ["corner", "topview"], 64)]
    again_a, again_b = rollout(plan), rollout(plan)
    assert all(np.array_equal(again_a.images[c], again_b.images[c]) for c in plan.cameras)
    alone = MetaworldConfig(tasks=("drawer-open-v3",), episodes_per_task=1, size=64, seed=7)
    generate(alone, tmp_path / "alone", workers=1)
    [solo] = ingest_generated(tmp_path / "alone", tmp_path / "corpus")
    frames = list(range(solo["n_frames"]))
    first_drawer = next(r for r in rows if r["task"] == TASKS["drawer-open-v3"].text)
    assert solo["n_frames"] == first_drawer["n_frames"]
    a, b = FrameReader(solo).read(frames), FrameReader(first_drawer).read(frames)
    assert all(np.array_equal(a[v], b[v]) for v in ("front", "top", "wrist"))


def test_rerun_is_a_no_op_and_a_foreign_folder_is_refused(generated, tmp_path):
    base, _, _ = generated
    assert generate(CONFIG, base / "ds").state == "up to date"
    other = MetaworldConfig(tasks=("reach-v3",), episodes_per_task=1, size=64)
    with pytest.raises(DatagenError, match="already exists and was not generated with these parameters"):
        generate(other, base / "ds")


def test_interrupted_run_resumes_and_a_crashing_episode_is_skipped(tmp_path, monkeypatch):
    config = MetaworldConfig(tasks=("reach-v3",), episodes_per_task=3, size=32, seed=1, cameras=("topview",))
    rendered = []
    real_render = generate_module.render_to_staging

    def killed_after_two(plan, staging):
        if len(rendered) == 2:
            raise KeyboardInterrupt
        rendered.append(plan.key)
        return real_render(plan, staging)

    monkeypatch.setattr(generate_module, "render_to_staging", killed_after_two)
    with pytest.raises(KeyboardInterrupt):
        generate(config, tmp_path / "ds")
    assert not (tmp_path / "ds").exists() and len(list((tmp_path / "ds.staging").rglob("*.npz"))) == 2

    real_rollout = staging_module.rollout

    def third_one_crashes(plan):
        if plan.index == 2:
            raise RuntimeError("MuJoCo Warning: Nan, Inf or huge value in QACC")
        return real_rollout(plan)

    rendered.clear()
    monkeypatch.setattr(generate_module, "render_to_staging", real_render)
    monkeypatch.setattr(staging_module, "rollout", third_one_crashes)
    report = generate(config, tmp_path / "ds")
    assert report.crashed == {"reach-v3-0002": "RuntimeError: MuJoCo Warning: Nan, Inf or huge value in QACC"}
    info = json.loads((tmp_path / "ds" / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 2 and not (tmp_path / "ds.staging").exists()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"tasks": ("fly-v3",)}, "unknown Metaworld task(s) ['fly-v3'] (valid: reach-v3, push-v3"),
        ({"cameras": ("fisheye",)}, "unknown Metaworld camera(s) ['fisheye'] (valid: corner, corner2"),
        ({"modes": ("lucky",)}, "unknown mode(s) ['lucky'] (valid: expert, partial, failure)"),
        ({"cameras": ("corner4", "behindGripper")}, "would share a view"),
        ({"size": 63}, "even number of pixels"),
    ],
)
def test_bad_parameters_list_the_valid_ones(kwargs, message):
    with pytest.raises(ValueError) as err:
        MetaworldConfig(**({"tasks": ("reach-v3",)} | kwargs))
    assert message in str(err.value)
