"""The authors' prompt format against the authors' own files (loaded here, never pasted): text, ids, labels, order."""

import copy
import re

import numpy as np
import pytest
import torch
import transformers
from typer.testing import CliRunner

from grm.authors_prompt import authors_question
from grm.camera_slots import slot_views
from grm.cli import app
from grm.models.hop_model import load_hop_model
from grm.models.samples import PairSample
from grm.models.vlm.grammar import AUTHORS_ANSWERS
from grm.models.vlm.model import VlmGRM, VlmOptions
from grm.models.vlm.tiny import write_tiny_checkpoint
from grm.score_text import ScoreFormatError, format_score_tenths, parse_score_tenths
from tests.authors_reference import REFERENCE, reference_constant, reference_function, reference_module
from tests.corpus_builders import labelled_raw_corpus

pytestmark = pytest.mark.skipif(not REFERENCE.exists(), reason="the authors' reference files are not here")
TASK = "put the red block in the bowl"


@pytest.fixture(scope="module")
def grm(tmp_path_factory):
    return VlmGRM.from_pretrained(write_tiny_checkpoint(tmp_path_factory.mktemp("tiny") / "q"), prompt_format="authors")


def sample(views=("top", "left_wrist", "right_wrist"), hop=0.271):
    rng = np.random.default_rng(3)
    pictures = {
        r: [rng.integers(0, 255, (60, 80, 3), dtype=np.uint8) for _ in views]
        for r in ("init", "goal", "before", "after")
    }  # noqa: E501
    return PairSample(TASK, list(views), [True] * len(views), True, True, pictures, hop)


def test_the_question_is_their_training_prompt_and_their_inference_prompt_quotes_the_task():
    generate = reference_module("dataset/utils/1_generate_data.py")
    assert authors_question(TASK) == generate.USER_PROMPT.format(task_description=TASK)
    inference = reference_constant("examples/inference.py", "SYSTEM_PROMPT")
    assert authors_question(TASK, quoted=True) == inference.format(task=TASK)


def test_answers_are_their_score_tags_and_parse_strictly():
    generate = reference_module("dataset/utils/1_generate_data.py")
    for first, before, after, last in [(1, 10, 37, 110), (1, 50, 20, 90), (1, 5, 5, 9), (1, 2, 9, 9)]:
        tag, percent = generate.format_score_tag(first, before, after, last)
        assert format_score_tenths(round(percent * 10)) == tag and parse_score_tenths(tag) == float(tag[7:-9])
        assert tag in AUTHORS_ANSWERS
    for bad in ["<score>+27%</score>", "<score>+127.0%</score>", "27.1", "<score>+2.71%</score>"]:
        with pytest.raises(ScoreFormatError):
            parse_score_tenths(bad)


def test_pictures_follow_their_order_and_one_camera_fills_every_slot(grm):
    generate = reference_module("dataset/utils/1_generate_data.py")
    order = generate.build_images_rel("ep", "first", "last", "bf", "af")
    cam = {"cam_high": "top", "cam_left_wrist": "left_wrist", "cam_right_wrist": "right_wrist"}
    role = {"first": "init", "last": "goal", "bf": "before", "af": "after"}
    s = sample()
    expected = [s.images[role[re.search(r"frame_(\w+)\.jpg", p).group(1)]][s.views.index(cam[p.split("/")[2]])]
                for p in order]  # fmt: skip
    assert all(a is b for a, b in zip(grm.format.pictures(s), expected, strict=True))
    assert slot_views(["front"], [True]) == ("front", "front", "front")
    assert slot_views(["front", "wrist"], [True, True]) == ("front", "wrist", "wrist")
    assert slot_views(["front", "top", "left_wrist", "right_wrist"], [True] * 4) == (
        "front",
        "left_wrist",
        "right_wrist",
    )
    assert slot_views(["front", "top"], [True, True], "front=top") == ("top", "front", "front")


def test_ids_labels_and_pixels_are_what_their_trainer_builds(grm):
    s = sample()
    batch = grm.collate([s])
    preprocess = reference_function(
        "train/qwenvl/data/data_qwen.py",
        "preprocess_qwen_2_visual",
        copy=copy,
        torch=torch,
        transformers=transformers,
        Dict=dict,
        List=list,
        IGNORE_INDEX=-100,
    )
    script = (REFERENCE / "train/scripts/finetune_grm.sh").read_text()
    bounds = {k: int(re.search(rf"--{k} (\d+)", script).group(1)) for k in ("min_pixels", "max_pixels")}
    images = copy.deepcopy(grm.processor.image_processor)
    images.size = {"shortest_edge": bounds["min_pixels"], "longest_edge": bounds["max_pixels"]}
    theirs = [images.preprocess(p, return_tensors="pt") for p in grm.format.pictures(s)]
    merged = [int(t["image_grid_thw"][0].prod()) // images.merge_size**2 for t in theirs]
    tokenizer = copy.deepcopy(grm.tokenizer)
    tokenizer.apply_chat_template = _ids_only(tokenizer.apply_chat_template)
    generate = reference_module("dataset/utils/1_generate_data.py")
    human = {"from": "human", "value": generate.USER_PROMPT.format(task_description=TASK)}
    expected = preprocess([[human, {"from": "gpt", "value": "<score>+27.1%</score>"}]], tokenizer, merged)
    assert batch.inputs["input_ids"].tolist() == expected["input_ids"].tolist()
    assert batch.labels.tolist() == expected["labels"].tolist()
    torch.testing.assert_close(batch.inputs["pixel_values"], torch.cat([t["pixel_values"] for t in theirs]))


def _ids_only(apply):
    """Their trainer's transformers returned a plain id list from apply_chat_template; this one may not."""

    def ids(*args, **kwargs):
        out = apply(*args, **kwargs)
        return list(out["input_ids"]) if hasattr(out, "keys") else out

    return ids


def test_constrained_answers_in_their_format_always_parse(grm):
    samples = [sample(), sample(views=("front",)), sample(views=("front", "wrist"))]
    answers = grm.answers(grm.collate_for_prediction(samples))
    assert all(a in AUTHORS_ANSWERS for a in answers)
    hops = grm.predict(samples)
    assert np.all(np.abs(hops) <= 1) and list(hops) == pytest.approx([parse_score_tenths(a) / 100 for a in answers])
    assert VlmOptions().prompt_format == "grm"


@pytest.mark.parametrize("lora", [True, False])
def test_a_checkpoint_in_their_format_fine_tunes_and_loads_back_in_it(tmp_path, lora):
    checkpoint = write_tiny_checkpoint(tmp_path / "released")  # a plain Qwen2.5-VL folder, as downloaded
    (checkpoint / "grm_vlm.json").write_text('{"prompt_format": "authors"}')
    assert load_hop_model(checkpoint).format.name == "authors"  # what `grm eval report --run` and GRMReward load
    corpus = labelled_raw_corpus(tmp_path / "c", episodes=4, frames=30)
    result = CliRunner().invoke(app, [
        "train", "vlm", "-c", str(corpus.root), "--run", str(tmp_path / "run"), "--model", str(checkpoint),
        "--max-steps", "2", "--batch-size", "2", "--eval-every", "0", "--workers", "0",
        "--camera-slots", "left_wrist=wrist", *([] if lora else ["--no-lora"]),
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    model = load_hop_model(tmp_path / "run")
    assert model.options.prompt_format == "authors" and model.options.camera_slots == "left_wrist=wrist"
    assert np.all(np.abs(model.predict([sample()])) <= 1)
