"""The compact GRM, the pair stream and the training loop on a small labelled corpus."""

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from grm.cli import app
from grm.models.compact import CompactConfig, CompactGRM
from grm.models.hop_model import load_hop_model
from grm.models.samples import PairSample
from grm.train import loop
from grm.train.adapt import AdaptArgs, adapt, corpus_demonstration, folder_demonstration
from grm.train.compact import train_compact
from grm.train.data import PairStream, make_loader
from grm.train.loop import TrainArgs
from grm.train.run_dir import RunError, latest_checkpoint, read_metrics
from grm.vocabulary import ROLES
from tests.corpus_builders import labelled_raw_corpus

CONFIG = CompactConfig(image_size=32, width=32, layers=1, heads=2)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return labelled_raw_corpus(tmp_path_factory.mktemp("train"))


def samples(n, views=("top", "wrist"), size=32, hop=0.5):
    rng = np.random.default_rng(0)
    return [
        PairSample("stack the cups", list(views), [True] * len(views), True, True,
                   {r: [rng.integers(0, 255, (size, size, 3), dtype=np.uint8) for _ in views] for r in ROLES}, hop)
        for _ in range(n)
    ]  # fmt: skip


def test_one_model_serves_any_number_of_views_and_hidden_context():
    model = CompactGRM(CONFIG)
    batch = model.collate(samples(3, views=("front",)) + samples(2, views=("top", "wrist", "left_wrist")))
    assert batch.slots.shape == (5, 4, 4) and batch.present.sum(dim=(1, 2)).tolist() == [4, 4, 4, 12, 12]
    assert batch.images.shape == (36, 3, 32, 32)  # only the pictures shown, each once
    hidden = samples(1)[0]
    hidden.goal_visible, hidden.view_mask = False, [True, False]
    first_view = [True, False, False, False]
    assert model.collate([hidden]).present[0].tolist() == [first_view, [False] * 4, first_view, first_view]
    hops = model.predict(samples(4) + [hidden])
    assert hops.shape == (5,) and np.all(np.abs(hops) <= 1)
    with pytest.raises(ValueError, match="at most 4"):
        model.collate(samples(1, views=("front", "top", "wrist", "left_wrist", "right_wrist")))
    with pytest.raises(ValueError, match="32px squares"):
        model.collate(samples(1, size=48))


def test_save_and_load_give_the_same_hops(tmp_path):
    model = CompactGRM(CompactConfig(image_size=32, width=32, layers=1, heads=2, classify_bins=10))
    inputs = samples(3)
    model.save_pretrained(tmp_path / "m")
    again = load_hop_model(tmp_path / "m")
    assert isinstance(again, CompactGRM) and again.config == model.config
    np.testing.assert_allclose(again.predict(inputs), model.predict(inputs), atol=1e-6)
    assert torch.isfinite(model.loss(model.collate(inputs)))


def test_stream_is_seeded_splits_apart_and_skips_exactly(corpus):
    train = [s.pair_id for _, s in zip(range(60), PairStream(corpus.root, "train", 32, seed=1), strict=False)]
    again = [s.pair_id for _, s in zip(range(60), PairStream(corpus.root, "train", 32, seed=1), strict=False)]
    other = [s.pair_id for _, s in zip(range(60), PairStream(corpus.root, "train", 32, seed=2), strict=False)]
    assert train == again and train != other
    val = list(PairStream(corpus.root, "val", 32, shuffle_buffer=0, epochs=1))
    assert val and not {s.pair_id for s in val} & set(train)
    first = next(iter(PairStream(corpus.root, "train", 32, seed=1)))
    assert first.images["before"][0].shape == (32, 32, 3) and -1 <= first.hop <= 1
    skipped = PairStream(corpus.root, "train", 32, seed=1, skip=lambda w, n: 10)
    assert [s.pair_id for _, s in zip(range(50), skipped, strict=False)] == train[10:60]
    loader = make_loader(corpus.root, "train", 8, CompactGRM(CONFIG).collate, 32, seed=1, workers=2)
    batch = next(iter(loader))
    assert batch.slots.shape[0] == 8


def test_training_lowers_the_loss(corpus, tmp_path):
    args = TrainArgs(max_steps=150, batch_size=16, eval_every=150, checkpoint_every=0, log_every=1, workers=2)
    result = train_compact(corpus.root, tmp_path / "run", CONFIG, args, 3e-3, resume=False)
    losses = [float(r["loss"]) for r in read_metrics(tmp_path / "run")]
    assert np.mean(losses[-20:]) < 0.6 * np.mean(losses[:20])
    assert result["step"] == 150 and float(result["val_mse"]) < 0.3  # predicting 0 everywhere scores about 1/3


def test_a_killed_run_resumes_bit_for_bit(corpus, tmp_path, monkeypatch):
    args = TrainArgs(max_steps=30, batch_size=16, eval_every=15, checkpoint_every=10, log_every=5, workers=0)
    train_compact(corpus.root, tmp_path / "run", CONFIG, args, 3e-3, resume=False)
    straight = load_hop_model(tmp_path / "run").state_dict()

    real_save = loop.save_checkpoint

    def killed_after_step_20(accelerator, run, step, train_args):
        real_save(accelerator, run, step, train_args)
        if step == 20:
            raise KeyboardInterrupt

    monkeypatch.setattr(loop, "save_checkpoint", killed_after_step_20)
    with pytest.raises(KeyboardInterrupt):
        train_compact(corpus.root, tmp_path / "resumed", CONFIG, args, 3e-3, resume=False)
    assert latest_checkpoint(tmp_path / "resumed").name == "step-0000020"
    monkeypatch.setattr(loop, "save_checkpoint", real_save)
    with pytest.raises(RunError, match="already holds this run; pass --resume"):
        train_compact(corpus.root, tmp_path / "resumed", CONFIG, args, 3e-3, resume=False)
    train_compact(corpus.root, tmp_path / "resumed", CONFIG, args, 3e-3, resume=True)
    resumed = load_hop_model(tmp_path / "resumed").state_dict()
    assert all(torch.equal(straight[k], resumed[k]) for k in straight)
    assert [r["step"] for r in read_metrics(tmp_path / "resumed")] == [
        r["step"] for r in read_metrics(tmp_path / "run")
    ]

    finished = train_compact(corpus.root, tmp_path / "run", CONFIG, args, 3e-3, resume=False)  # up to date
    assert finished["step"] == args.max_steps
    with pytest.raises(RunError, match=r"holds another run \(differs in \['lr'\]\)"):
        train_compact(corpus.root, tmp_path / "run", CONFIG, args, 1e-2, resume=True)


def test_adaptation_to_one_demonstration_writes_a_child_run(corpus, tmp_path):
    args = TrainArgs(max_steps=10, batch_size=16, eval_every=0, checkpoint_every=0, workers=0)
    train_compact(corpus.root, tmp_path / "parent", CONFIG, args, 3e-3, resume=False)
    episode, keyframes = corpus_demonstration(corpus.root, "cups:episode_003")
    adapt_args = AdaptArgs(steps=30, lr=3e-3, pairs=64, chunk_size=4)
    result = adapt(tmp_path / "parent", tmp_path / "child", episode, keyframes, adapt_args)
    assert result["pairs"] == 64 and result["mse_after"] < result["mse_before"]
    child = load_hop_model(tmp_path / "child")
    assert isinstance(child, CompactGRM)
    identity = (tmp_path / "child" / "run.json").read_text()
    assert str((tmp_path / "parent").resolve()) in identity and "cups:episode_003" in identity
    folder, folder_keyframes = folder_demonstration(corpus.root.parent / "raw" / "episode_001", "stack the cups",
                                                    {"cam_high": "top", "cam_left_wrist": "wrist"})  # fmt: skip
    assert folder["n_frames"] == 65 and folder_keyframes == [0, 32, 64] and folder["views"] == ["top", "wrist"]


def test_train_and_adapt_commands(corpus, tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["train", "compact", "-c", str(corpus.root), "--run", str(tmp_path / "r"),
                                 "--max-steps", "4", "--batch-size", "8", "--image-size", "32", "--width", "32",
                                 "--layers", "1", "--eval-every", "0", "--workers", "0"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "step 4" in result.output and (tmp_path / "r" / "model" / "model.safetensors").exists()
    result = runner.invoke(app, ["adapt", "--run", str(tmp_path / "r"), "--out", str(tmp_path / "a"),
                                 "--video", str(corpus.root.parent / "raw" / "episode_000"), "--task", "stack the cups",
                                 "--view", "cam_high=top", "--view", "cam_left_wrist=wrist", "--steps", "3",
                                 "--chunk-size", "4"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "MSE" in result.output
    refused = runner.invoke(app, ["train", "compact", "-c", str(tmp_path / "nothing"), "--run", str(tmp_path / "x")])
    assert refused.exit_code == 2 and "has no" in refused.output
