import pytest

from grm.annotate.workflow import propose_all
from grm.annotations import AnnotationStore
from grm.corpus import Corpus
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.ingest.source import SourceSpec
from tests.builders import build_raw


@pytest.fixture
def corpus(tmp_path):
    """Two raw-video episodes (40 and 60 frames, views top and wrist) with the dataset's keyframes."""
    raw = build_raw(tmp_path / "raw", {"episode_000": 40, "episode_001": 60})
    corpus = Corpus(tmp_path / "corpus")
    views = {"cam_high": "top", "cam_left_wrist": "wrist"}
    ingest(corpus, [SourceSpec(name="cups", format="raw_video", root=raw, views=views)], IngestOptions())
    return corpus


@pytest.fixture
def proposed_corpus(corpus):
    """The same with a proposal for each episode."""
    store = AnnotationStore.of_corpus(corpus.root)
    propose_all(corpus, store)
    store.close()
    return corpus
