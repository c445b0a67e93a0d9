"""`grm annotate serve` in headless Chromium: the real server on loopback, the embedded Rerun viewer, two annotators.

Needs Debian's `chromium` (`make test` installs it: scripts/install-browser.sh) driven by Playwright's Python API.
Screenshots go to $GRM_SCREENSHOTS (docs/images for the docs) or the test's temporary folder.
"""

import os
import shutil
import threading
import time
from pathlib import Path

import pytest
import uvicorn

from grm.annotate.web.app import create_app
from grm.annotate.web.config import ServeConfig
from grm.annotations import AnnotationStore
from grm.pipeline.keyframes import build_keyframes

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is in the dev extra")
CHROMIUM = os.environ.get("GRM_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(not CHROMIUM, reason="no chromium on PATH: scripts/install-browser.sh installs it")
EP = "cups:episode_001"
VIEWPORT = {"width": 1400, "height": 900}


@pytest.fixture
def server(proposed_corpus):
    web = uvicorn.Server(uvicorn.Config(create_app(proposed_corpus.root, ServeConfig()), host="127.0.0.1", port=0,
                                        log_level="warning"))  # fmt: skip
    thread = threading.Thread(target=web.run, daemon=True)
    thread.start()
    while not web.started:
        time.sleep(0.05)
    yield f"http://127.0.0.1:{web.servers[0].sockets[0].getsockname()[1]}"
    web.should_exit = True
    thread.join(10)


@pytest.fixture
def browser():
    with sync_api.sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=CHROMIUM)
        yield launched
        launched.close()


def open_episode(browser, url: str, author: str):
    page = browser.new_context(viewport=VIEWPORT).new_page()
    page.goto(f"{url}/episodes/{EP}")
    page.fill("#author", author)
    page.locator("#author").dispatch_event("change")
    return page


def head(corpus):
    store = AnnotationStore.of_corpus(corpus.root)
    try:
        return store.head(EP), store.history(EP)
    finally:
        store.close()


def press(page, key: str, answer: str | None = None) -> None:
    """Press a key (and answer the question it asks); wait until the page shows the decision it made."""
    rows = page.locator("#history tbody tr")
    before = rows.count()
    page.keyboard.press(key)
    if answer is not None:
        page.fill("#ask-input", answer)
        page.keyboard.press("Enter")
    sync_api.expect(rows).to_have_count(before + 1)


def test_two_annotators_review_an_episode_in_the_browser(server, browser, proposed_corpus, tmp_path):
    shots = Path(os.environ.get("GRM_SCREENSHOTS") or tmp_path)
    shots.mkdir(parents=True, exist_ok=True)
    listing = browser.new_context(viewport=VIEWPORT).new_page()
    listing.goto(server + "/")
    assert listing.locator("table.episodes tbody tr").count() == 2
    listing.select_option("select[name=status]", "proposed")
    listing.wait_for_url("**status=proposed**")
    assert listing.locator("table.episodes tbody tr").count() == 2
    listing.screenshot(path=shots / "annotate-list.png")
    listing.click(f"a[href='/episodes/{EP}']")
    assert listing.locator("#shortcuts").inner_text().count("\n") >= 6

    alice = open_episode(browser, server, "alice")
    bob = open_episode(browser, server, "bob")
    bob.evaluate("grmReview.page.poll = false")  # bob's view goes stale: his next decision meets alice's
    alice.wait_for_function("document.body.dataset.viewer === 'started' && grmReview.page.lastEvent", timeout=120_000)

    # the real viewer: clicking its time panel moves its time, and the page follows it
    box = alice.locator("#viewer-canvas").bounding_box()
    alice.mouse.click(box["x"] + box["width"] * 0.6, box["y"] + box["height"] - 15)
    alice.wait_for_function("grmReview.page.frame > 0", timeout=30_000)
    frame = int(alice.text_content("#frame"))
    press(alice, "k")
    decision, _ = head(proposed_corpus)
    assert frame in decision.keyframes and (decision.author, decision.status) == ("alice", "needs-review")

    # exact frames: the viewer's events simulated at its API boundary (`frame` timeline, then `time` in ns)
    alice.evaluate("grmReview.viewerEvent(JSON.stringify({type: 'time_update', time: 45}))")
    assert alice.text_content("#frame") == "45"
    press(alice, "k")
    press(alice, "]")
    assert 46 in head(proposed_corpus)[0].keyframes and 45 not in head(proposed_corpus)[0].keyframes
    alice.evaluate("grmReview.viewerEvent(JSON.stringify({type: 'timeline_change', timeline: 'time', time: 3e9}))")
    assert alice.text_content("#frame") == "45"  # 3 s at 15 fps
    press(alice, "x")
    assert 46 not in head(proposed_corpus)[0].keyframes
    press(alice, "r", answer="grasp")
    sync_api.expect(alice.locator("#segments")).to_contain_text("grasp")
    press(alice, "a")
    accepted, history = head(proposed_corpus)
    assert accepted.status == "accepted" and "grasp" in accepted.names
    assert alice.locator("#history tbody tr").count() == len(history) == 7
    assert [d.replaces for d in history[1:]] == [d.id for d in history[:-1]]

    # bob decides on the view he loaded before alice's decisions: his decision wins and he is told
    bob.keyboard.press("j")
    bob.fill("#ask-input", "the grasp starts later")
    bob.keyboard.press("Enter")
    sync_api.expect(bob.locator("#message")).to_contain_text(f"conflict: alice made decision {accepted.id}")
    rejected, history = head(proposed_corpus)
    assert (rejected.author, rejected.status, rejected.note, rejected.replaces) == (
        "bob", "rejected", "the grasp starts later", accepted.id)  # fmt: skip
    sync_api.expect(alice.locator("#message")).to_contain_text(f"bob made decision {rejected.id}", timeout=10_000)
    sync_api.expect(alice.locator("#status")).to_have_text("rejected")
    alice.screenshot(path=shots / "annotate-episode.png")

    # the next episode in the queue, accepted from the page: `grm keyframes` takes it like a CLI decision
    alice.keyboard.press("n")
    alice.wait_for_url("**/episodes/cups:episode_000")
    press(alice, "a")
    table, _ = build_keyframes(proposed_corpus)
    rows = {r["episode_id"]: r for r in table.to_pylist()}
    assert rows["cups:episode_000"]["provenance"] == "annotation" and rows[EP]["provenance"] != "annotation"
