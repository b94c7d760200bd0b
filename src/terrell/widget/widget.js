// terrell's notebook widget (terrell.widget.Viewer): the viewer's renderer and site (renderer.js,
// site.js, state.js) drawing into a canvas of the notebook's output, its state the widget's traits.
//
// This module is never loaded as it is: terrell.widget.bundle inlines it with the viewer's modules into
// one ES module (anywidget's _esm). Its top-level `fetch` below is therefore the one the viewer's
// modules call: the site's files (site.json, the panorama, the colour tables, the sky) come from the
// kernel over the widget's comm, as `terrell view`'s server sends them, and the shaders from the bundle.

import { Renderer } from "./renderer.js";
import { Site } from "./site.js";
import { normaliseState, defaultState, wrapDegrees, clampFov, MAX_BETA } from "./state.js";
import { SHADERS } from "./shaders.js";

/** The scheme of the widget's files: `terrell-widget:/<model>/<path>` (a hierarchical URL, so the
 * site's relative URLs resolve against it). */
const SCHEME = "terrell-widget:";
/** The files of each view's site, by the view's key. */
const views = new Map();

/** The viewer's fetch in the widget: a `terrell-widget:` URL is a shader of the bundle or a file of the
 * model's site, asked of the kernel; any other URL is the browser's. */
// eslint-disable-next-line no-unused-vars
function fetch(input, init = {}) {
  const url = typeof input === "string" ? input : input.href || input.url;
  if (!url.startsWith(SCHEME)) return globalThis.fetch(input, init);
  const [, key, ...rest] = new URL(url).pathname.split("/");
  const path = rest.map(decodeURIComponent).join("/");
  if (path.startsWith("shaders/")) {
    const text = SHADERS[path.slice("shaders/".length)];
    return Promise.resolve(text === undefined ? new Response("no such shader", { status: 404 }) : new Response(text));
  }
  const files = views.get(key);
  if (!files) return Promise.resolve(new Response("the widget is closed", { status: 410 }));
  return files.ask(path, init.signal);
}

/** The bytes of a message's buffer (a DataView, a typed array or an ArrayBuffer). */
const bytesOf = (b) => (b instanceof ArrayBuffer ? b : b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength));

/** The files of one view's site: each asked of the kernel by a custom message naming the view (every
 * view of a model hears every answer), answered with its bytes. */
class Files {
  constructor(model, key) {
    this.model = model;
    this.key = key;
    this.pending = new Map(); // request id → resolve
    this.count = 0;
    this.onMessage = (message, buffers) => {
      if (!message || message.kind !== "file" || message.key !== this.key) return;
      const resolve = this.pending.get(message.id);
      if (!resolve) return;
      this.pending.delete(message.id);
      if (message.status === 200) resolve(new Response(bytesOf(buffers[0])));
      else resolve(new Response(message.message || "not found", { status: message.status }));
    };
    model.on("msg:custom", this.onMessage);
  }

  ask(path, signal) {
    const id = ++this.count;
    return new Promise((resolve, reject) => {
      this.pending.set(id, resolve);
      if (signal) signal.addEventListener("abort", () => { this.pending.delete(id); reject(new DOMException("aborted", "AbortError")); });
      this.model.send({ kind: "fetch", key: this.key, id, path });
    });
  }

  close() {
    this.model.off("msg:custom", this.onMessage);
    for (const resolve of this.pending.values()) resolve(new Response("the widget is closed", { status: 410 }));
    this.pending.clear();
  }
}

/** The viewer's state of the model's traits (the names: the Python class's _state_names). */
function stateOf(model) {
  const names = model.get("_state_names");
  const partial = {};
  for (const [trait, key] of Object.entries(names)) partial[key] = model.get(trait);
  partial.stars = model.get("stars") ? (model.get("magnitude_limit") ?? "all") : null;
  return normaliseState(partial, defaultState());
}

/** The traits the frame was drawn from, as they were (screenshot() compares them with its own). */
function traitsOf(model) {
  const traits = {};
  for (const trait of [...Object.keys(model.get("_state_names")), "stars", "magnitude_limit", "size"]) traits[trait] = model.get(trait);
  return traits;
}

/** Rapidities of a table fetch are rounded up to 1/TABLE_BUCKETS, so that nearby speeds share one (as the page's). */
const TABLE_BUCKETS = 8;
/** Milliseconds of quiet after a frame before it is sent to the kernel (screenshot()). */
const FRAME_SETTLE_MS = 150;

function render({ model, el }) {
  const key = `${Date.now().toString(36)}-${Math.random().toString(36).slice(2)}`;
  const files = new Files(model, key);
  views.set(key, files);
  el.classList.add("terrell-widget");
  const canvas = document.createElement("canvas");
  canvas.tabIndex = 0;
  canvas.setAttribute("aria-label", "relativistic view: drag to look, wheel to zoom");
  const message = document.createElement("div");
  message.className = "terrell-message";
  message.hidden = true;
  el.append(canvas, message);

  let renderer = null;
  let site = null;
  let frameRequested = false;
  let frameTimer = 0;
  let pending = null; // tables or sky in flight
  let closed = false;

  const fail = (e) => {
    message.textContent = `terrell widget: ${e.message}`;
    message.hidden = false;
    model.set("error", String(e.message));
    model.save_changes();
  };

  const size = () => {
    const [w, h] = model.get("size");
    canvas.width = w;
    canvas.height = h;
    canvas.style.aspectRatio = `${w} / ${h}`;
    canvas.style.maxWidth = `${w}px`;
  };

  /** The tables and the sky the state needs, fetched; resolves when they serve it. */
  async function ensure(state) {
    if (!renderer.tablesServe(state)) {
      const eta = Math.atanh(Math.min(state.beta, MAX_BETA));
      const bucket = Math.ceil(eta * TABLE_BUCKETS - 1e-9) / TABLE_BUCKETS;
      renderer.setTables(await site.tables(state.spectrum, Math.exp(-bucket), Math.exp(bucket)));
    }
    if (!renderer.skyServes(state)) {
      renderer.checkSky();
      renderer.setSky(await site.skyData());
    }
  }

  function draw() {
    if (closed || !renderer || !renderer.panorama) return;
    const state = stateOf(model);
    if (!renderer.tablesServe(state) || !renderer.skyServes(state)) {
      if (!pending) pending = ensure(state).then(requestFrame, fail).finally(() => { pending = null; });
      return; // keep the last frame until they arrive
    }
    const traits = traitsOf(model);
    renderer.render(state);
    if (renderer.lastGlError) fail(new Error(`WebGL error 0x${renderer.lastGlError.toString(16)}`));
    clearTimeout(frameTimer);
    frameTimer = setTimeout(() => sendFrame(traits), FRAME_SETTLE_MS);
  }

  /** The frame as drawn, with the traits it shows, to the kernel (Viewer.screenshot). */
  function sendFrame(traits) {
    if (closed) return;
    const { width, height, data } = renderer.readPixels();
    model.send({ kind: "frame", width, height, traits }, undefined, [data.buffer]);
  }

  function requestFrame() {
    if (frameRequested) return;
    frameRequested = true;
    requestAnimationFrame(() => { frameRequested = false; draw(); });
  }

  const onChange = () => { size(); requestFrame(); };
  model.on("change", onChange);

  // Drag to look, wheel to zoom: the traits follow, and so does Python.
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    drag = { x: e.clientX, y: e.clientY, look: [...model.get("look_deg")] };
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const state = stateOf(model);
    const span = state.projection === "equirect" ? 360 : state.fov;
    const k = span / Math.max(1, canvas.clientWidth);
    const look = [wrapDegrees(drag.look[0] - (e.clientX - drag.x) * k), Math.min(90, Math.max(-90, drag.look[1] + (e.clientY - drag.y) * k)), drag.look[2]];
    model.set("look_deg", look);
    model.save_changes();
  });
  const release = () => { drag = null; };
  canvas.addEventListener("pointerup", release);
  canvas.addEventListener("pointercancel", release);
  canvas.addEventListener("wheel", (e) => {
    const state = stateOf(model);
    if (state.projection === "equirect") return;
    e.preventDefault();
    const delta = e.deltaMode === 1 ? e.deltaY * 16 : e.deltaY;
    model.set("fov_deg", clampFov(state.fov * Math.exp(delta * 0.001), state.projection));
    model.save_changes();
  }, { passive: false });

  size();
  (async () => {
    renderer = new Renderer(canvas);
    renderer.onTiles = requestFrame;
    const base = `${SCHEME}/${key}/`;
    [site] = await Promise.all([Site.load(base), renderer.init(`${base}shaders/`)]);
    renderer.setPanorama(await site.panorama(site.description.panorama, renderer.maxTextureSize), site);
    await ensure(stateOf(model));
    if (model.get("error")) { model.set("error", ""); model.save_changes(); }
    draw();
  })().catch(fail);

  return () => {
    closed = true;
    clearTimeout(frameTimer);
    views.delete(key);
    files.close();
    model.off("change", onChange);
    if (renderer) {
      if (renderer.tileSet) renderer.tileSet.dispose();
      const lose = renderer.gl.getExtension("WEBGL_lose_context");
      if (lose) lose.loseContext();
    }
  };
}

export default { render };
