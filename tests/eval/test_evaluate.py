"""Evaluation of a trained compact GRM on held-out episodes, its report and the `grm eval` commands."""

import json

import numpy as np
import pytest
import rerun.chunk as rc
from typer.testing import CliRunner

from grm.cli import app
from grm.eval.baselines import BASELINES
from grm.eval.evaluate import EvalConfig, aggregate_voc, evaluate
from grm.eval.perspectives import PERSPECTIVES
from grm.eval.report import write_report


@pytest.fixture(scope="module")
def results(trained):
    corpus, _, model = trained
    return evaluate(corpus, model, 32, EvalConfig(stride=5, robustness_strides=(5, 10, 20)))


def mean_voc(results, density, method):
    return results["voc_overall"][density][method]["voc"]


def test_every_perspective_and_baseline_is_scored_on_the_same_episodes(results):
    assert results["episodes"] == results["voc_episodes"] == 2
    assert results["methods"] == [*PERSPECTIVES, *BASELINES]
    assert len(results["voc_rows"]) == 3 * len(results["methods"]) * 2
    for density in ("sparse", "medium", "dense"):
        for method in PERSPECTIVES:
            assert mean_voc(results, density, method) > mean_voc(results, density, "random")
    assert mean_voc(results, "dense", "fused") > 0.8 and mean_voc(results, "dense", "fused+consistency") > 0.8
    for curve in results["curves"].values():
        assert curve.frames[0] == 0 and curve.frames[1] == 5
        for values in curve.progress.values():
            assert values.shape == (len(curve.frames),) and np.all((values >= 0) & (values <= 1))
    assert [j["judged"] for j in results["judgments"]] == ["SE", "SE"]
    assert results["judgment"]["overall"]["accuracy"] == 1.0


def test_robustness_compares_each_stride_with_the_finest(results):
    for method in ("fused", "fused+consistency"):
        divergence = results["robustness"]["divergence"][method]
        assert list(divergence) == ["5", "10", "20"] and divergence["5"] == 0.0
        assert all(0 <= d < 0.5 for d in divergence.values())
        assert divergence["20"] > 0  # a coarser interval changes the curve somewhat


def test_no_goal_and_shuffled_variants(trained):
    corpus, _, model = trained
    blind = evaluate(corpus, model, 32, EvalConfig(densities=("dense",), robustness_strides=(), no_goal=True))
    for curve in blind["curves"].values():  # no goal: no backward perspective, fusion of incremental + forward
        t = len(curve.frames)
        assert np.isnan(curve.progress["backward"]).all() and np.isnan(curve.hops.backward).all()
        assert curve.answers == {"incremental": t - 1, "forward": t, "backward": 0, "fused": 2 * t - 1,
                                 "fused+consistency": 2 * t - 1}  # fmt: skip
        np.testing.assert_allclose(curve.weights, 1.0)  # the consistency check needs both anchors: off
        assert curve.progress["fused+consistency"][-1] > 0.6  # and progress still rises to the end
    assert [j["judged"] for j in blind["judgments"]] == ["SE", "SE"]
    assert blind["robustness"] is None
    shuffled = evaluate(corpus, model, 32, EvalConfig(densities=("dense",), robustness_strides=(), shuffled=True))
    for eid, curve in shuffled["curves"].items():
        assert sorted(curve.frames) == sorted(blind["curves"][eid].frames) and curve.frames != sorted(curve.frames)


def test_undefined_trajectories_are_counted_not_scored():
    rows = [{"g": "a", "density": "dense", "method": "m", "voc": v} for v in (0.5, None, 1.0)]
    rows.append({"g": "b", "density": "dense", "method": "m", "voc": None})
    table = aggregate_voc(rows, "g")
    assert table["a"]["dense"]["m"] == {"voc": 0.75, "trajectories": 3, "undefined": 1, "unparsable": 0, "answers": 0}
    assert table["b"]["dense"]["m"] == {"voc": None, "trajectories": 1, "undefined": 1, "unparsable": 0, "answers": 0}


class Garbled:
    """The trained model, but every third answer unparsable (NaN), as a VLM that writes no score would give."""

    def __init__(self, model):
        self.model, self.image_size = model, model.image_size

    def predict(self, samples, batch_size=None):
        out = self.model.predict(samples, batch_size).copy()
        out[::3] = np.nan
        return out


def test_unparsable_answers_make_episodes_undetermined_and_are_counted(trained, tmp_path):
    corpus, _, model = trained
    results = evaluate(corpus, Garbled(model), 32, EvalConfig(densities=("dense",), robustness_strides=()))
    for j in results["judgments"]:  # about a third of the answers: past the 10% share
        assert j["judged"] == "undetermined" and j["correct"] is False and j["unparsable"] > 0.3 * j["answers"]
    overall = results["judgment"]["overall"]
    assert overall["accuracy"] == 0.0 and overall["undetermined"] == 2
    assert overall["confusion"]["success"] == {"SE": 0, "PSE": 0, "FE": 0, "undetermined": 2}
    for method in PERSPECTIVES:  # VOC undefined, never scored on a curve built from a third of made-up steps
        assert results["voc_overall"]["dense"][method]["voc"] is None
        assert results["voc_overall"]["dense"][method]["undefined"] == 2
    assert results["voc_overall"]["dense"]["random"]["voc"] is not None  # the baselines read no answer
    for curve in results["curves"].values():
        for values in curve.progress.values():
            assert not np.isnan(values).any()  # held, not spread
    counts = results["unparsable"]
    answers = sum(3 * len(c.frames) - 1 for c in results["curves"].values())
    assert counts["fused+consistency"]["answers"] == answers and counts["random"] == {"unparsable": 0, "answers": 0}
    assert counts["fused+consistency"]["unparsable"] == counts["incremental"]["unparsable"] + counts["forward"][
        "unparsable"] + counts["backward"]["unparsable"] > 0  # fmt: skip
    out = write_report(results, tmp_path / "report", plots=0, recordings=0)
    assert json.loads((out / "metrics.json").read_text())["unparsable"] == counts
    text = (out / "report.md").read_text()
    n = counts["fused+consistency"]["unparsable"]
    assert f"| fused+consistency | {n} | {answers} |" in text and "| all | 2 | 0.00 | 2 |" in text


def entity_chunks(path):
    out = {}
    for chunk in rc.RrdReader(path).store().stream():
        out.setdefault(chunk.entity_path, []).append(chunk)
    return out


def test_report_holds_tables_plots_and_a_recording_per_episode(results, tmp_path):
    out = write_report(results, tmp_path / "report", plots=1)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["voc_overall"]["dense"]["fused"]["trajectories"] == 2 and "curves" not in metrics
    text = (out / "report.md").read_text()
    assert "| fused+consistency |" in text and "| distance-to-goal |" in text and "| all | 2 | 1.00 | 0 |" in text
    pngs = sorted(p.name for p in (out / "plots").iterdir())
    assert len(pngs) == 3 and {"confusion.png", "interval_robustness.png"} <= set(pngs)
    assert all((out / "plots" / p).read_bytes()[:4] == b"\x89PNG" for p in pngs)
    recordings = sorted((out / "recordings").iterdir())
    assert len(recordings) == 2
    chunks = entity_chunks(recordings[0])
    assert {"/views/top", "/views/wrist", "/hop/incremental", "/consistency/w", "/judgment"} <= set(chunks)
    assert any(path.startswith("/progress/fused") for path in chunks)
    eid = recordings[0].stem.replace("__", ":")
    forward = [v for c in chunks["/progress/forward"] for v in c.to_record_batch().to_pydict()["Scalars:scalars"]]
    np.testing.assert_allclose(np.ravel(forward), results["curves"][eid].progress["forward"], atol=1e-6)
    write_report(results, out, plots=0, recordings=1)  # a re-run replaces the folder as a whole
    assert sorted(p.name for p in (out / "plots").iterdir()) == ["confusion.png", "interval_robustness.png"]
    assert len(list((out / "recordings").iterdir())) == 1


def invoke(*args):
    result = CliRunner().invoke(app, [str(a) for a in args])
    return result.exit_code, result.output


def test_eval_commands(trained, tmp_path):
    corpus, run, _ = trained
    code, output = invoke("eval", "voc", "--corpus", corpus.root, "--run", run, "--densities", "sparse,dense",
                          "--json-out", tmp_path / "voc.json")  # fmt: skip
    assert code == 0, output
    assert "fused+consistency" in output and set(json.loads((tmp_path / "voc.json").read_text())["voc_overall"]) == {
        "sparse", "dense"}  # fmt: skip
    code, output = invoke("eval", "judge", "--corpus", corpus.root, "--run", run, "--final", "0.99")
    assert code == 0 and "Completion judgment" in output
    code, output = invoke("eval", "report", "--corpus", corpus.root, "--run", run, "--out", tmp_path / "r",
                          "--strides", "10,20", "--plots", "0")  # fmt: skip
    assert code == 0, output
    assert (tmp_path / "r" / "report.md").exists() and len(list((tmp_path / "r" / "recordings").iterdir())) == 2
    code, output = invoke("eval", "voc", "--corpus", corpus.root, "--run", tmp_path / "missing")
    assert code == 2 and "holds no grm model" in output
    code, output = invoke("eval", "voc", "--corpus", corpus.root, "--run", run, "--split", "val")
    assert code == 2 and "no usable val episode" in output
    code, output = invoke("eval", "trap", "--out", tmp_path / "trap", "--seeds", "4", "--episodes", "100")
    assert code == 0, output
    assert "naive" in (tmp_path / "trap" / "trap.md").read_text() and (tmp_path / "trap" / "trap.png").exists()
