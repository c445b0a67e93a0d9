"""The VLM GRM on a tiny Qwen2.5-VL built in code: prompt, labels, SFT, LoRA, constrained answers, runs."""

import numpy as np
import pytest
import torch
from accelerate.commands.config.config_args import load_config_from_file
from typer.testing import CliRunner

from grm.cli import app
from grm.models.hop_model import load_hop_model
from grm.models.samples import PairSample
from grm.models.vlm.grammar import ANSWERS, ScoreGrammar, ScoreTokens, UnsupportedTokenizerError
from grm.models.vlm.model import VlmGRM
from grm.models.vlm.prompt import hop_messages
from grm.models.vlm.tiny import tiny_tokenizer, write_tiny_checkpoint
from grm.score_text import parse_score
from grm.train.vlm import VlmTrainOptions, parameter_groups, prepare_model
from grm.vocabulary import ROLES
from tests.corpus_builders import labelled_raw_corpus

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return write_tiny_checkpoint(tmp_path_factory.mktemp("tiny") / "qwen")


def samples(n, hop=0.25, views=("front", "wrist")):
    rng = np.random.default_rng(1)
    return [
        PairSample("open the drawer", list(views), [True] * len(views), True, True,
                   {r: [rng.integers(0, 255, (56, 56, 3), dtype=np.uint8) for _ in views] for r in ROLES}, hop)
        for _ in range(n)
    ]  # fmt: skip


def test_prompt_names_every_shown_picture_and_leaves_hidden_ones_out():
    sample = samples(1, views=("front", "top", "wrist"))[0]
    messages, pictures = hop_messages(sample)
    slots = [c for c in messages[1]["content"] if c["type"] == "image"]
    assert len(slots) == len(pictures) == 2 + 2 * 3
    text = "".join(c.get("text", "") for c in messages[1]["content"])
    assert "Task: open the drawer" in text and "AFTER, wrist camera" in text and "START" in text
    sample.view_mask, sample.goal_visible = [False, True, True], False
    messages, pictures = hop_messages(sample)
    text = "".join(c.get("text", "") for c in messages[1]["content"])
    assert len(pictures) == 1 + 2 * 2 and "front camera" not in text and "GOAL" not in text
    assert "Reference pictures, overhead camera" in text


def test_labels_cover_only_the_answer_and_training_lowers_the_loss(checkpoint):
    grm = VlmGRM.from_pretrained(checkpoint)
    batch = grm.collate(samples(2, hop=0.15) + samples(1, hop=-0.04))
    answers = [
        grm.tokenizer.decode(ids[labels != -100])
        for ids, labels in zip(batch.inputs["input_ids"], batch.labels, strict=True)
    ]
    assert answers == ["<score>+15%</score><|im_end|>"] * 2 + ["<score>-4%</score><|im_end|>"]
    assert "mm_token_type_ids" in batch.inputs and batch.inputs["pixel_values"].shape[0] > 0
    torch.manual_seed(0)
    optimizer = torch.optim.AdamW(grm.model.parameters(), lr=2e-3)
    losses = []
    for _ in range(12):
        loss = grm.loss(batch)
        loss.backward()
        optimizer.step()
        optimizer.zero_grad()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0]


def test_constrained_answers_always_parse(checkpoint):
    grm = VlmGRM.from_pretrained(checkpoint)  # random weights: left alone they would babble
    inputs = samples(5, views=("front",)) + samples(2, views=("top", "wrist", "left_wrist"))
    answers = grm.answers(grm.collate_for_prediction(inputs))
    assert len(answers) == 7 and all(a in ANSWERS for a in answers)
    hops = grm.predict(inputs, batch_size=3)
    assert np.all(np.abs(hops) <= 1) and [parse_score(a) / 100 for a in answers] == pytest.approx(list(hops))


def test_lora_trains_only_adapters_and_merges_into_the_same_model(checkpoint, tmp_path):
    grm = prepare_model(VlmTrainOptions(model=str(checkpoint), lora=True, lora_rank=4))
    trainable = [n for n, p in grm.model.named_parameters() if p.requires_grad]
    assert trainable and all("lora_" in n and "language_model" in n for n in trainable)
    assert [g["name"] for g in parameter_groups(grm, VlmTrainOptions(model="x"))] == ["llm"]
    for p in grm.model.parameters():
        if p.requires_grad:
            torch.nn.init.normal_(p, std=0.02)  # LoRA B starts at 0: make the adapters matter
    batch = grm.collate(samples(2))
    grm.model.eval()  # no LoRA dropout
    with torch.no_grad():
        before = grm.model(**batch.inputs).logits
    grm.save_pretrained(tmp_path / "merged")
    merged = load_hop_model(tmp_path / "merged")
    merged.model.eval()
    with torch.no_grad():
        after = merged.model(**batch.inputs).logits
    torch.testing.assert_close(after, before, atol=1e-4, rtol=1e-4)
    full = prepare_model(VlmTrainOptions(model=str(checkpoint), lora=False))
    assert [g["name"] for g in parameter_groups(full, VlmTrainOptions(model="x"))] == ["vision", "projector", "llm"]


def test_a_vlm_run_from_the_command_line_loads_back_and_predicts(checkpoint, tmp_path):
    corpus = labelled_raw_corpus(tmp_path / "c", episodes=4, frames=40)
    run = tmp_path / "run"
    result = CliRunner().invoke(app, [
        "train", "vlm", "-c", str(corpus.root), "--run", str(run), "--model", str(checkpoint), "--max-steps", "3",
        "--batch-size", "2", "--eval-every", "0", "--workers", "0", "--lr-llm", "1e-3",
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    model = load_hop_model(run)
    assert isinstance(model, VlmGRM) and np.all(np.abs(model.predict(samples(2))) <= 1)


@pytest.mark.parametrize(
    ("name", "kind", "machines"),
    [("fsdp.yaml", "FSDP", 1), ("deepspeed_zero3.yaml", "DEEPSPEED", 1),
     ("fsdp_multinode.yaml", "FSDP", 2), ("deepspeed_zero3_multinode.yaml", "DEEPSPEED", 2)],
)  # fmt: skip
def test_shipped_accelerate_configs_parse(name, kind, machines):
    config = load_config_from_file(str(ROOT / "grm" / "train" / "configs" / name))
    assert config.distributed_type.value == kind and config.mixed_precision == "bf16"
    assert config.num_machines == machines and config.num_processes == 8 * machines  # 8 GPUs a machine, all counted
    if machines > 1:  # each node passes its own --machine_rank; all meet at the rank-0 node
        assert config.machine_rank == 0 and config.main_process_ip and config.rdzv_backend == "static"
    if kind == "FSDP":
        layers = config.fsdp_config["fsdp_transformer_layer_cls_to_wrap"].split(",")
        assert layers == ["Qwen2_5_VLDecoderLayer", "Qwen2_5_VLVisionBlock"]
        assert config.fsdp_config["fsdp_sharding_strategy"] == ("HYBRID_SHARD" if machines > 1 else "FULL_SHARD")
        assert config.fsdp_config["fsdp_state_dict_type"] == "FULL_STATE_DICT"  # the loop gathers before saving
    else:
        assert config.deepspeed_config["zero_stage"] == 3 and config.deepspeed_config["zero3_save_16bit_model"]
        launcher = config.deepspeed_config.get("deepspeed_multinode_launcher")
        assert launcher == ("standard" if machines > 1 else None)  # standard: torchrun on each node, no ssh


def multi_character_tokenizer(drop: tuple[str, ...] = ()):
    """A byte-level BPE whose vocabulary has no single-character token at all: answers come in 2 tokens.

    `<score>+` / `<score>-` then `N%</score>`, plus `<score>0%</score>`, and a decoy `<score>+100` that nothing
    finishes (no `%</score>` token): a grammar that only checks prefixes walks into it and stops unfinished.
    """
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers
    from transformers import PreTrainedTokenizerFast

    pieces = ["<score>+", "<score>-", "<score>0%</score>", "<score>+100", *(f"{n}%</score>" for n in range(1, 101))]
    vocab = {t: i for i, t in enumerate(["<|endoftext|>", "<|im_end|>", *(p for p in pieces if p not in drop)])}
    tokenizer = Tokenizer(models.BPE(vocab=vocab, merges=[]))
    tokenizer.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    tokenizer.decoder = decoders.ByteLevel()
    return PreTrainedTokenizerFast(tokenizer_object=tokenizer, eos_token="<|im_end|>", pad_token="<|endoftext|>")


def constrained_walks(tokenizer, tokens, choose=None, limit=25):
    """Every answer the grammar lets a generation write (`choose=None`: all paths), as decoded texts."""
    grammar = ScoreGrammar(tokenizer, prompt_length=1, tokens=tokens)
    finished, stack = [], [[tokenizer.pad_token_id]]
    while stack:
        ids = stack.pop()
        scores = grammar(torch.tensor([ids]), torch.zeros(1, len(tokenizer)))[0]
        allowed = torch.nonzero(scores == 0).flatten().tolist()
        assert allowed and len(ids) <= limit
        if allowed == [tokenizer.eos_token_id]:
            finished.append(tokenizer.decode(ids[1:], skip_special_tokens=True))
            continue
        stack += [ids + [t] for t in (allowed if choose is None else [choose(allowed)])]
    return finished


def test_a_tokenizer_without_single_characters_is_fully_constrained():
    tokenizer = multi_character_tokenizer()
    tokens = ScoreTokens(tokenizer)
    written = constrained_walks(tokenizer, tokens)
    assert sorted(written) == sorted(ANSWERS)  # every answer, each one way, and never the unfinished <score>+100
    decoy = tokenizer.convert_tokens_to_ids("<score>+100")
    assert decoy not in tokens.next_tokens("")


def test_a_byte_level_bpe_with_single_characters_only_writes_answers():
    tokenizer = tiny_tokenizer()
    tokens = ScoreTokens(tokenizer)
    rng = np.random.default_rng(0)
    written = [w for _ in range(200) for w in constrained_walks(tokenizer, tokens, lambda a: a[rng.integers(len(a))])]
    assert len(written) == 200 and set(written) <= ANSWERS
    single = [tokenizer.convert_tokens_to_ids(c) for c in "<s"]
    assert single[0] in tokens.next_tokens("") and single[1] in tokens.next_tokens("<")  # char by char works too


def test_a_tokenizer_that_cannot_spell_every_answer_is_refused_at_load():
    with pytest.raises(UnsupportedTokenizerError, match=r"cannot spell 2 of the 201 score answers .*'<score>\+57%"):
        ScoreTokens(multi_character_tokenizer(drop=("57%</score>",)))
    with pytest.raises(UnsupportedTokenizerError, match="cannot spell 201 of the 201"):
        ScoreTokens(multi_character_tokenizer(drop=("<score>+", "<score>-", "<score>0%</score>", "<score>+100")))
