// The Rerun web viewer of the installed rerun-sdk (served from /viewer/), started on a canvas of this page.
// Its events (JSON strings: time_update, timeline_change, selection_change, ...) go to `onEvent`.
window.grmStartViewer = async function (canvas, rrdUrl, onEvent, onStatus) {
  await new Promise((resolve, reject) => {
    const script = document.createElement("script");
    script.src = "/viewer/re_viewer.js";
    script.onload = resolve;
    script.onerror = () => reject(new Error("could not load /viewer/re_viewer.js"));
    document.head.appendChild(script);
  });
  onStatus("loading the viewer…");
  await wasm_bindgen({ module_or_path: "/viewer/re_viewer_bg.wasm" });
  const renderer = new URLSearchParams(location.search).get("renderer");
  const handle = new wasm_bindgen.WebHandle({
    hide_welcome_screen: true,
    persist: false,
    enable_history: false,
    check_for_updates_on_startup: false,
    render_backend: renderer || undefined,
    on_viewer_event: onEvent,
  });
  await handle.start(canvas);
  handle.add_receiver(new URL(rrdUrl, location.href).href);
  const watch = () => {
    if (handle.has_panicked()) onStatus("the viewer crashed: " + handle.panic_message());
    else setTimeout(watch, 1000);
  };
  watch();
  window.grmViewerHandle = handle;
  return handle;
};
