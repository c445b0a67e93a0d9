"""The review web app over HTTP: list and filters, decisions and their history, conflicts, bad input, the token."""

import pytest
from fastapi.testclient import TestClient

from grm.annotate.web.app import create_app
from grm.annotate.web.config import ServeConfig
from grm.annotations import AnnotationStore
from grm.pipeline.keyframes import build_keyframes

EP = "cups:episode_001"


@pytest.fixture
def client(proposed_corpus):
    return TestClient(create_app(proposed_corpus.root, ServeConfig()))


def post(client, episode=EP, **body):
    return client.post(f"/api/episodes/{episode}", json={"author": "alice", **body})


def test_the_list_filters_and_counts(client):
    page = client.get("/")
    assert page.status_code == 200 and "2 episodes" in page.text and "proposed <b>2</b>" in page.text
    head = client.get(f"/api/episodes/{EP}").json()["head"]
    assert post(client, action="accept", base=head["id"]).status_code == 200
    accepted = client.get("/", params={"status": "accepted"}).text
    assert EP in accepted and "cups:episode_000" not in accepted and "1 shown" in accepted
    assert "cups:episode_000" in client.get("/", params={"author": "grm-proposer"}).text
    assert "0 shown" in client.get("/", params={"task": "no such task"}).text


def test_keys_become_decisions_with_history_and_the_keyframes_stage_uses_the_accepted_one(client, proposed_corpus):
    state = client.get(f"/api/episodes/{EP}").json()
    proposal = state["head"]
    assert state["proposed"]["id"] == proposal["id"] and state["dataset"]["keyframes"] == [0, 30, 59]
    answer = post(client, action="insert", base=proposal["id"], frame=12).json()
    assert answer["conflict"] is None
    made = answer["decision"]
    assert 12 in made["keyframes"] and made["status"] == "needs-review" and made["replaces"] == proposal["id"]
    moved = post(client, action="move", base=made["id"], frame=13, delta=1).json()["decision"]
    assert 13 in moved["keyframes"] and 12 not in moved["keyframes"]
    renamed = post(client, action="rename", base=moved["id"], frame=14, name="grasp").json()["decision"]
    assert "grasp" in renamed["names"]
    accepted = post(client, action="accept", base=renamed["id"]).json()
    assert accepted["decision"]["status"] == "accepted" and accepted["state"]["current"]["status"] == "accepted"
    history = AnnotationStore.of_corpus(proposed_corpus.root).history(EP)
    assert [d.status for d in history] == ["proposed", "needs-review", "needs-review", "needs-review", "accepted"]
    assert [d.replaces for d in history[1:]] == [d.id for d in history[:-1]]
    assert {d.author for d in history[1:]} == {"alice"} and history[1].note == "web: inserted a keyframe at frame 12"
    table, _ = build_keyframes(proposed_corpus)
    row = next(r for r in table.to_pylist() if r["episode_id"] == EP)
    assert row["provenance"] == "annotation" and row["keyframes"] == history[-1].keyframes


def test_a_decision_made_on_an_older_view_wins_and_reports_the_conflict(client):
    base = client.get(f"/api/episodes/{EP}").json()["head"]["id"]
    bob = client.post(f"/api/episodes/{EP}", json={"author": "bob", "action": "accept", "base": base}).json()
    alice = post(client, action="reject", base=base, note="grasp is late").json()
    assert alice["conflict"]["id"] == bob["decision"]["id"] and alice["conflict"]["author"] == "bob"
    assert alice["state"]["head"]["status"] == "rejected" and len(alice["state"]["history"]) == 3


@pytest.mark.parametrize(
    ("body", "status", "message"),
    [
        ({"action": "insert", "frame": "twelve"}, 422, "frame: Input should be a valid integer"),
        ({"action": "insert", "frame": 600}, 400, "needs a frame in 0..59"),
        ({"action": "insert"}, 400, "needs a frame in 0..59"),
        ({"action": "move", "frame": 0, "delta": -1}, 400, "must lie in the episode's frames"),
        ({"action": "move", "frame": 0, "delta": 5}, 400, "by one frame"),
        ({"action": "reject"}, 400, "needs a reason"),
        ({"action": "teleport", "frame": 3}, 400, "unknown action"),
        ({"action": "accept", "author": " "}, 400, "needs an author"),
        ({"action": "accept", "base": 999}, 400, "decision 999 is not about"),
    ],
)
def test_bad_input_is_a_4xx_with_its_reason(client, body, status, message):
    answer = post(client, **body)
    assert answer.status_code == status and message in answer.json()["detail"]


def test_unknown_episodes_are_404_pages(client):
    page = client.get("/episodes/cups:nope")
    assert page.status_code == 404 and "no usable episode &#39;cups:nope&#39;" in page.text and "<html" in page.text
    assert client.get("/api/episodes/cups:nope").status_code == 404
    assert client.get("/recordings/cups:nope.rrd").status_code == 404
    assert post(client, episode="cups:nope", action="accept").status_code == 404
    assert client.get("/viewer/secrets.txt").status_code == 404


def test_the_recording_and_signals_are_made_on_first_view(client, proposed_corpus):
    signals = client.get(f"/api/signals/{EP}").json()["signals"]
    assert len(signals["visual_change"]) == 60
    recording = client.get(f"/recordings/{EP}.rrd")
    assert recording.status_code == 200 and recording.content[:4] == b"RRF2"
    assert (proposed_corpus.root / "reviews" / "web" / "cups" / "episode_001.rrd").is_file()


def test_a_token_guards_every_request(proposed_corpus):
    web = TestClient(create_app(proposed_corpus.root, ServeConfig(token="s3cret")), follow_redirects=False)
    assert web.get("/").status_code == 401 and web.get(f"/api/episodes/{EP}").status_code == 401
    assert web.get(f"/api/episodes/{EP}", headers={"Authorization": "Bearer s3cret"}).status_code == 200
    link = web.get("/", params={"token": "s3cret", "status": "proposed"})
    assert link.status_code == 303 and link.headers["location"].endswith("/?status=proposed")
    assert web.get("/").status_code == 200  # the cookie the link set
    with pytest.raises(ValueError, match="give a --token"):
        ServeConfig(host="0.0.0.0")
    assert ServeConfig(host="0.0.0.0", token="t").host == "0.0.0.0" and ServeConfig(host="::1").token is None
