// The page's own timeline: keyframe sets as ticks, the current frame, and the proposal signals as plots.
window.grmDrawStrip = function (svg, state, signals, frame, onPick) {
  const n = state.episode.n_frames, W = 1000, lane = 22;
  const x = (f) => (n > 1 ? (f / (n - 1)) * W : 0);
  const parts = [];
  const sets = [
    ["current", state.current],
    ["proposed", state.proposed],
    ["accepted", state.accepted],
    ["dataset", state.dataset],
  ];
  sets.forEach(([kind, set], i) => {
    const y = i * lane;
    parts.push(`<text class="lane-name" x="2" y="${y + 14}">${kind}</text>`);
    if (!set) return;
    set.keyframes.forEach((k, j) => {
      parts.push(`<line class="tick ${kind}" data-kind="${kind}" data-frame="${k}" x1="${x(k)}" x2="${x(k)}" y1="${y + 2}" y2="${y + lane - 2}"/>`);
      if (kind === "current" && j < set.names.length) {
        const mid = (x(k) + x(set.keyframes[j + 1])) / 2;
        parts.push(`<text class="seg-name" x="${mid}" y="${y + 15}" text-anchor="middle">${escapeHtml(set.names[j])}</text>`);
      }
    });
  });
  const top = sets.length * lane + 4, height = 36;
  Object.entries(signals || {}).forEach(([name, values], i) => {
    const y0 = top + i * (height + 4), lo = Math.min(...values), hi = Math.max(...values), span = hi - lo || 1;
    const points = values.map((v, f) => `${x(f).toFixed(1)},${(y0 + height - ((v - lo) / span) * height).toFixed(1)}`);
    parts.push(`<polyline class="signal ${name}" data-signal="${name}" points="${points.join(" ")}"/>`);
    parts.push(`<text class="lane-name" x="2" y="${y0 + 12}">${name}</text>`);
  });
  parts.push(`<line id="cursor" class="cursor" x1="${x(frame)}" x2="${x(frame)}" y1="0" y2="220"/>`);
  svg.innerHTML = parts.join("");
  svg.onclick = (event) => {
    const box = svg.getBoundingClientRect();
    onPick(Math.round(((event.clientX - box.left) / box.width) * (n - 1)));
  };
};

function escapeHtml(text) {
  return text.replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
}
