// The episode page: follows the viewer's time, turns keys into decisions, and shows everyone's decisions.
(() => {
  const page = {
    state: JSON.parse(document.getElementById("state").textContent),
    frame: 0,
    timeline: "frame",
    signals: null,
    lastEvent: null,
    poll: true,
  };
  const $ = (id) => document.getElementById(id);
  const n = page.state.episode.n_frames, fps = page.state.episode.fps;
  const api = "/api/episodes/" + encodeURIComponent(page.state.episode.episode_id);

  function say(text, kind = "info") {
    $("message").className = kind;
    $("message").textContent = text;
  }

  function setFrame(frame) {
    page.frame = Math.min(Math.max(Math.round(frame), 0), n - 1);
    $("frame").textContent = page.frame;
    const cursor = $("cursor");
    if (cursor) {
      const x = n > 1 ? (page.frame / (n - 1)) * 1000 : 0;
      cursor.setAttribute("x1", x);
      cursor.setAttribute("x2", x);
    }
  }

  // The viewer's API boundary: every event the embedded Rerun viewer sends comes through here.
  function viewerEvent(json) {
    const event = typeof json === "string" ? JSON.parse(json) : json;
    page.lastEvent = event.type;
    if (event.type === "timeline_change") page.timeline = event.timeline;
    if (event.type !== "time_update" && event.type !== "timeline_change") return;
    // the `frame` timeline counts frames; `time` is a duration in nanoseconds
    setFrame(page.timeline === "time" ? (event.time / 1e9) * fps : event.time);
  }

  function render() {
    const s = page.state;
    $("status").textContent = s.current.status;
    $("status").className = "badge " + s.current.status;
    $("segments").tBodies[0].innerHTML = s.current.names
      .map((name, j) => `<tr><td>${j + 1}</td><td>${s.current.keyframes[j]}</td><td>${s.current.keyframes[j + 1]}</td><td>${escapeHtml(name)}</td></tr>`)
      .join("");
    $("history").tBodies[0].innerHTML = s.history
      .map((d) => `<tr data-decision="${d.id}"><td>${d.id}</td><td><span class="badge ${d.status}">${d.status}</span></td><td>${escapeHtml(d.author)}</td><td>${d.at.slice(0, 19).replace("T", " ")}</td><td>${d.keyframes.join(",")}</td><td>${escapeHtml(d.note)}</td></tr>`)
      .join("");
    grmDrawStrip($("strip"), s, page.signals, page.frame, setFrame);
  }

  function author() {
    const name = $("author").value.trim();
    if (!name) {
      say("type your name in the annotator field first: every decision carries it", "error");
      $("author").focus();
    }
    return name;
  }

  async function act(action, extra = {}) {
    const who = author();
    if (!who) return;
    const body = { action, author: who, base: page.state.head ? page.state.head.id : null, frame: page.frame, ...extra };
    const response = await fetch(api, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
    const answer = await response.json();
    if (!response.ok) {
      say(answer.detail, "error");
      return;
    }
    page.state = answer.state;
    render();
    const d = answer.decision;
    if (answer.conflict) {
      const c = answer.conflict;
      say(`conflict: ${c.author} made decision ${c.id} (${c.status}) after this page last updated; your decision ${d.id} replaced it, both are in the history`, "conflict");
    } else {
      say(`decision ${d.id}: ${d.status} by ${d.author}`, "ok");
    }
  }

  function ask(label, then) {
    $("ask-label").textContent = label;
    $("ask").hidden = false;
    $("ask-input").value = "";
    $("ask-input").focus();
    $("ask").onsubmit = (event) => {
      event.preventDefault();
      $("ask").hidden = true;
      then($("ask-input").value);
    };
  }
  $("ask-cancel").onclick = () => ($("ask").hidden = true);

  const keys = {
    k: () => act("insert"),
    "[": () => act("move", { delta: -1 }),
    "]": () => act("move", { delta: 1 }),
    x: () => act("delete"),
    Delete: () => act("delete"),
    r: () => ask(`name of the segment at frame ${page.frame}`, (name) => act("rename", { name })),
    a: () => act("accept"),
    j: () => ask("why is it rejected?", (note) => act("reject", { note })),
    n: () => {
      if (page.state.next) location.href = "/episodes/" + page.state.next;
      else say("no other episode waits for review", "ok");
    },
  };
  // capture: the viewer's canvas handles keys too, and these must not reach it
  window.addEventListener(
    "keydown",
    (event) => {
      if (event.target.closest && event.target.closest(".grm-input")) return;
      if (event.ctrlKey || event.metaKey || event.altKey || !(event.key in keys)) return;
      event.preventDefault();
      event.stopPropagation();
      keys[event.key]();
    },
    true,
  );
  document.querySelectorAll("button[data-key]").forEach((b) => (b.onclick = () => keys[b.dataset.key]()));

  // other annotators' decisions show up without a reload: the last one wins the view
  async function poll() {
    try {
      const response = page.poll ? await fetch(api) : { ok: false };
      if (response.ok) {
        const fresh = await response.json();
        const seen = page.state.head ? page.state.head.id : null;
        if ((fresh.head ? fresh.head.id : null) !== seen) {
          page.state = fresh;
          render();
          if (fresh.head && fresh.head.author !== $("author").value.trim()) {
            say(`${fresh.head.author} made decision ${fresh.head.id} (${fresh.head.status}); the page shows it`, "conflict");
          }
        }
      }
    } finally {
      setTimeout(poll, 2000);
    }
  }

  async function start() {
    render();
    setTimeout(poll, 2000);
    const status = (text) => ($("viewer-status").textContent = text);
    try {
      const response = await fetch("/api/signals/" + encodeURIComponent(page.state.episode.episode_id));
      if (!response.ok) throw new Error((await response.json()).detail);
      page.signals = (await response.json()).signals;
      render();
      status("starting the viewer…");
      const rrd = "/recordings/" + encodeURIComponent(page.state.episode.episode_id) + ".rrd";
      await grmStartViewer($("viewer-canvas"), rrd, viewerEvent, status);
      status("");
      document.body.dataset.viewer = "started";
    } catch (error) {
      status("viewer unavailable: " + error.message + " (the strip below still picks frames)");
      document.body.dataset.viewer = "failed";
    }
  }

  window.grmReview = { viewerEvent, setFrame, page };
  start();
})();
