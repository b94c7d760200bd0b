// terrell viewer: state ↔ URL, controls, HUD, file open/drop, and the test hook `window.terrell`.
// Everything it shows comes from its site (site.js): a static folder, or `terrell view`'s server.

import {
  defaultState, normaliseState, stateToQuery, queryToState, clampFov, wrapDegrees, setDefaults,
  gammaOf, apparentFov, orientationMatrix, focalLength, cameraRay, rotate, restDirection,
  motionOf, directionAngles, shiftsColour, MAX_BETA, SKY_FRAMES,
} from "./state.js";
import { OPTIONS } from "./options.js";
import { Renderer } from "./renderer.js";
import { Site, decodedPanorama } from "./site.js";
import { Flight } from "./xr.js";
import { MagicWindow } from "./motion.js";

const $ = (id) => document.getElementById(id);
const canvas = $("view");
let renderer = null;
let site = null;
let state = queryToState(location.search);
let panoramaMeta = null;
let fixedSize = null; // [w, h] drawing-buffer size set by the test hook; null: follow the window
let pendingTables = null; // promise of a table fetch in flight
let tablesError = null;
let pendingSky = null; // promise of the sky's fetch in flight
let skyError = null;
let frameRequested = false;
let flight = null; // the headset's session (xr.js), when one is running

// --- messages ---------------------------------------------------------------------------------------

let messageTimer = 0;
function showMessage(text, kind = "error") {
  const m = $("message");
  m.textContent = text;
  m.className = kind;
  m.hidden = false;
  clearTimeout(messageTimer);
  messageTimer = setTimeout(() => { m.hidden = true; }, kind === "error" ? 8000 : 3000);
}

// --- state ------------------------------------------------------------------------------------------

/** Fastest the URL follows a continuous change (a drag, a pinch, the phone's motion, the slider):
 * browsers refuse more than about a hundred history updates in ten seconds. */
const LIVE_URL_MS = 150;
let urlTimer = 0;
let urlWritten = 0;

/** Merge `partial` into the state, then the controls, the HUD, the frame and the URL follow; a `live`
 * change (one of a stream) writes the URL at most every LIVE_URL_MS, the last one always. */
function setState(partial, { fromControls = false, live = false } = {}) {
  state = normaliseState(partial, state);
  clearTimeout(urlTimer);
  const wait = live ? urlWritten + LIVE_URL_MS - performance.now() : 0;
  if (wait > 0) urlTimer = setTimeout(writeUrl, wait);
  else writeUrl();
  if (!fromControls) syncControls();
  updateHud();
  requestFrame();
}

function writeUrl() {
  const url = `${location.pathname}?${stateToQuery(state)}${location.hash}`;
  if (url !== location.pathname + location.search + location.hash) history.replaceState(null, "", url);
  urlWritten = performance.now();
}

function syncControls() {
  const eta = Math.atanh(Math.min(state.beta, MAX_BETA));
  const slider = $("rapidity");
  if (Math.abs(Number(slider.value) - eta) > 5e-5) slider.value = String(eta);
  if (document.activeElement !== $("beta")) $("beta").value = String(state.beta);
  $("lock-heading").checked = state.heading !== null;
  $("heading-text").textContent = state.heading
    ? `heading: yaw ${state.heading[0].toFixed(1)}°, pitch ${state.heading[1].toFixed(1)}°`
    : "heading: along the view";
  $("effects").value = state.effects;
  $("spectrum").value = state.spectrum;
  $("spectrum").disabled = !shiftsColour(state);
  $("auto-exposure").checked = state.exposure === "auto";
  $("exposure").disabled = state.exposure === "auto";
  if (state.exposure !== "auto" && document.activeElement !== $("exposure")) $("exposure").value = String(state.exposure);
  $("stars").checked = state.stars !== null;
  $("magnitude").disabled = state.stars === null;
  if (document.activeElement !== $("magnitude")) $("magnitude").value = typeof state.stars === "number" ? String(state.stars) : "";
  $("cmb").checked = state.cmb;
  $("sky-frame").value = state.sky_frame;
  $("sky-frame").disabled = state.stars === null;
  $("tonemap").value = state.tonemap;
  $("projection").value = state.projection;
  $("fov").disabled = state.projection === "equirect";
  if (document.activeElement !== $("fov")) $("fov").value = String(Number(state.fov.toFixed(2)));
}

function fmt(x, digits = 4) {
  if (!Number.isFinite(x)) return "∞";
  if (x !== 0 && (Math.abs(x) >= 1e5 || Math.abs(x) < 1e-3)) return x.toExponential(3);
  return Number(x.toPrecision(digits)).toString();
}

function updateHud() {
  const b = state.beta;
  $("hud-beta").textContent = b >= 0.99 ? b.toFixed(6) : fmt(b, 4);
  $("hud-gamma").textContent = fmt(gammaOf(b), 5);
  $("hud-d-ahead").textContent = fmt(Math.sqrt((1 - b) / (1 + b)), 4);
  $("hud-d-behind").textContent = fmt(Math.sqrt((1 + b) / (1 - b)), 4);
  $("hud-fov").textContent = state.projection === "equirect" ? "360°" : `${fmt(state.fov, 4)}°`;
  $("hud-apparent").textContent = `${apparentFov(state).toFixed(1)}°`;
  $("hud-exposure").textContent = state.exposure === "auto"
    ? `exposure auto (${renderer ? renderer.lastExposureEv.toFixed(2) : "…"} EV)` : `exposure ${state.exposure} EV`;
  $("hud-name").textContent = panoramaMeta ? `${panoramaMeta.name} (${panoramaMeta.width}×${panoramaMeta.height})` : "";
}

// --- rendering --------------------------------------------------------------------------------------

function resizeCanvas() {
  let w, h;
  if (fixedSize) [w, h] = fixedSize;
  else {
    const dpr = window.devicePixelRatio || 1;
    w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  }
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
}

/** Rapidities of a table fetch are rounded up to 1/TABLE_BUCKETS, so that a slider's small moves share one. */
const TABLE_BUCKETS = 8;

/** Make sure the colour tables serve `wanted` (the page's state, or the headset's); resolves when they do. */
function ensureTables(wanted = state) {
  if (!renderer || !site || renderer.tablesServe(wanted)) return Promise.resolve();
  if (!pendingTables) {
    // The Doppler range of a bucket of speeds that covers β: D in [e^{−η_b}, e^{η_b}], η_b ≥ η.
    const eta = Math.atanh(Math.min(wanted.beta, MAX_BETA));
    const bucket = Math.ceil(eta * TABLE_BUCKETS - 1e-9) / TABLE_BUCKETS;
    pendingTables = site.tables(wanted.spectrum, Math.exp(-bucket), Math.exp(bucket))
      .then((tables) => { renderer.setTables(tables); tablesError = null; })
      .catch((e) => { tablesError = e; showMessage(`colour tables: ${e.message}`); })
      .finally(() => { pendingTables = null; });
  }
  // Another fetch may be needed if the state moved on while this one ran.
  return pendingTables.then(() => (tablesError || renderer.tablesServe(wanted) ? undefined : ensureTables(flight && flight.session ? flight.state : state)));
}

/** Make sure the sky (stars, Planck table) is loaded if the state shows one; resolves when it is. */
function ensureSky() {
  if (!renderer || !site || renderer.skyServes(state) || skyError) return Promise.resolve();
  if (!pendingSky) {
    showMessage("loading the star catalogue…", "info");
    pendingSky = Promise.resolve()
      .then(() => renderer.checkSky())
      .then(() => site.skyData())
      .then((data) => { renderer.setSky(data); $("message").hidden = true; })
      .catch((e) => { skyError = e; showMessage(`sky: ${e.message}`); })
      .finally(() => { pendingSky = null; });
  }
  return pendingSky;
}

function drawNow() {
  if (flight && flight.session) return; // the headset draws its own frames
  resizeCanvas();
  if (!renderer || !renderer.panorama) return;
  if (!renderer.tablesServe(state)) {
    ensureTables().then(requestFrame);
    return; // keep the last frame until the tables arrive
  }
  if (!renderer.skyServes(state)) {
    if (!skyError) ensureSky().then(requestFrame);
    return; // keep the last frame until the sky arrives (or, if it cannot, say so)
  }
  renderer.render(state);
  hook.lastFrameMs = renderer.lastFrameMs;
  if (state.exposure === "auto") updateHud();
}

function requestFrame() {
  if (frameRequested) return;
  frameRequested = true;
  requestAnimationFrame(() => {
    frameRequested = false;
    drawNow();
  });
}

// --- panorama loading -------------------------------------------------------------------------------

/** Show a panorama: site.js's levels of it. */
function showPanorama(panorama) {
  renderer.setPanorama(panorama, site);
  panoramaMeta = panorama.meta;
  updateHud();
  requestFrame();
}

/** Extensions the page decodes itself; other files go to terrell view's server, where there is one. */
const BROWSER_DECODES = [".jpg", ".jpeg", ".png"];

async function openFile(file) {
  const extension = (file.name.match(/\.[^.]*$/) || [""])[0].toLowerCase();
  showMessage(`decoding ${file.name}…`, "info");
  try {
    // A 16-bit PNG keeps its 16 bits only through terrell's decoder; without a server, 8 bits.
    const deep = extension === ".png" && (await pngBitDepth(file)) === 16;
    if (BROWSER_DECODES.includes(extension) && !(deep && site.description.upload)) {
      showPanorama(await decodedPanorama(file, file.name, renderer.maxTextureSize));
    } else if (site.description.upload) {
      const r = await fetch(site.url(site.description.upload), {
        method: "POST",
        headers: { "X-Filename": encodeURIComponent(file.name), "Content-Type": "application/octet-stream" },
        body: file,
      });
      if (!r.ok) throw new Error((await r.text()).trim() || `HTTP ${r.status}`);
      showPanorama(await site.panorama(await r.json(), renderer.maxTextureSize));
    } else {
      throw new Error(`this browser decodes JPEG and PNG panoramas; ${extension || "this"} files need terrell view (pip install terrell)`);
    }
    showMessage(`opened ${file.name}`, "info");
  } catch (e) {
    showMessage(`cannot open ${file.name}: ${e.message}`);
  }
}

/** The bit depth of a PNG file (its IHDR's byte 24), or 0 if it is no PNG. */
async function pngBitDepth(file) {
  const head = new Uint8Array(await file.slice(0, 25).arrayBuffer());
  const signature = [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a];
  return head.length === 25 && signature.every((b, i) => head[i] === b) ? head[24] : 0;
}

// --- controls ---------------------------------------------------------------------------------------

/** Fill the menus and the ranges of the controls from terrell's options (options.js). */
function buildControls() {
  for (const key of ["effects", "spectrum", "tonemap", "projection"]) {
    const menu = OPTIONS.menus[key];
    const select = $(key);
    select.replaceChildren(...menu.choices.map((choice) => {
      const option = document.createElement("option");
      option.value = choice;
      option.textContent = choice;
      option.title = menu.descriptions[choice];
      return option;
    }));
  }
  $("sky-frame").replaceChildren(...SKY_FRAMES.map((frame) => {
    const option = document.createElement("option");
    option.value = frame;
    option.textContent = frame;
    return option;
  }));
  $("rapidity").max = String(Math.atanh(MAX_BETA));
  $("beta").max = String(MAX_BETA);
  $("fov").max = String(OPTIONS.fov_range_deg.fisheye[1]);
  $("fov").min = String(OPTIONS.fov_range_deg.perspective[0]);
}

function bindControls() {
  $("panel").addEventListener("submit", (e) => e.preventDefault());
  $("panel-toggle").addEventListener("click", () => $("panel").classList.toggle("collapsed"));
  $("rapidity").addEventListener("input", () => {
    const beta = Math.tanh(Number($("rapidity").value));
    setState({ beta: Number(beta.toPrecision(9)) }, { fromControls: true, live: true });
    $("beta").value = String(state.beta);
  });
  $("beta").addEventListener("change", () => setState({ beta: Number($("beta").value) }));
  $("lock-heading").addEventListener("change", () => {
    setState({ heading: $("lock-heading").checked ? [state.look[0], state.look[1]] : null });
  });
  for (const key of ["effects", "spectrum", "tonemap", "projection"]) {
    $(key).addEventListener("change", () => setState({ [key]: $(key).value }));
  }
  $("exposure").addEventListener("change", () => setState({ exposure: Number($("exposure").value) }));
  const starsOf = () => {
    if (!$("stars").checked) return null;
    const text = $("magnitude").value.trim();
    return text === "" || !Number.isFinite(Number(text)) ? "all" : Number(text);
  };
  // Turning the sky on again tries its fetch again if it failed.
  const sky = (partial) => { skyError = null; setState(partial); };
  $("stars").addEventListener("change", () => sky({ stars: starsOf() }));
  $("magnitude").addEventListener("change", () => sky({ stars: starsOf() }));
  $("cmb").addEventListener("change", () => sky({ cmb: $("cmb").checked }));
  $("sky-frame").addEventListener("change", () => setState({ sky_frame: $("sky-frame").value }));
  $("auto-exposure").addEventListener("change", () => {
    const ev = renderer ? Number(renderer.lastExposureEv.toFixed(2)) : 0;
    setState({ exposure: $("auto-exposure").checked ? "auto" : ev });
  });
  $("fov").addEventListener("change", () => setState({ fov: Number($("fov").value) }));
  $("reset").addEventListener("click", () => setState(defaultState()));
  $("fullscreen").addEventListener("click", () => {
    if (document.fullscreenElement) document.exitFullscreen();
    else document.documentElement.requestFullscreen().catch((e) => showMessage(`fullscreen: ${e.message}`));
  });
  $("screenshot").addEventListener("click", screenshot);
  $("vr").addEventListener("click", () => (flight.session ? flight.exit() : enterVr()));
  $("motion").addEventListener("click", toggleMotion);
  $("open").addEventListener("click", () => $("file").click());
  $("file").addEventListener("change", () => {
    const f = $("file").files[0];
    if (f) openFile(f);
    $("file").value = "";
  });

  // Drag to look, pinch to zoom, shift-click to head there (pointer events: mouse, pen and touch).
  const pointers = new Map();
  let drag = null;
  let pinch = null;
  canvas.addEventListener("pointerdown", (e) => {
    canvas.focus();
    if (e.shiftKey && e.button === 0) {
      headAt(e.offsetX, e.offsetY);
      return;
    }
    canvas.setPointerCapture(e.pointerId);
    pointers.set(e.pointerId, [e.clientX, e.clientY]);
    if (pointers.size === 1) drag = { x: e.clientX, y: e.clientY, look: [...state.look] };
    if (pointers.size === 2) {
      const [a, b] = [...pointers.values()];
      pinch = { distance: Math.hypot(a[0] - b[0], a[1] - b[1]), fov: state.fov };
      drag = null;
    }
    canvas.classList.add("dragging");
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!pointers.has(e.pointerId)) return;
    pointers.set(e.pointerId, [e.clientX, e.clientY]);
    if (pinch && pointers.size >= 2) {
      const [a, b] = [...pointers.values()];
      const d = Math.hypot(a[0] - b[0], a[1] - b[1]);
      if (d > 0) setState({ fov: pinch.fov * (pinch.distance / d) }, { live: true });
      return;
    }
    if (!drag) return;
    // Degrees per CSS pixel: the horizontal field of view across the canvas (360° for equirect).
    const span = state.projection === "equirect" ? 360 : state.fov;
    const k = span / Math.max(1, canvas.clientWidth);
    if (magic.active) {
      // The device holds the look; a sideways drag turns it about the vertical.
      magic.nudge(-(e.clientX - drag.x) * k);
      drag.x = e.clientX;
      return;
    }
    const look = [wrapDegrees(drag.look[0] - (e.clientX - drag.x) * k), Math.min(90, Math.max(-90, drag.look[1] + (e.clientY - drag.y) * k)), drag.look[2]];
    setState({ look }, { live: true });
  });
  const release = (e) => {
    pointers.delete(e.pointerId);
    if (pointers.size === 0) setState({}); // the URL at once, where the drag or pinch ended
    if (pointers.size < 2) pinch = null;
    if (pointers.size === 0) { drag = null; canvas.classList.remove("dragging"); }
    else if (pointers.size === 1) {
      const [p] = [...pointers.values()];
      drag = { x: p[0], y: p[1], look: [...state.look] };
    }
  };
  canvas.addEventListener("pointerup", release);
  canvas.addEventListener("pointercancel", release);
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const delta = e.deltaMode === 1 ? e.deltaY * 16 : e.deltaY;
    setState({ fov: clampFov(state.fov * Math.exp(delta * 0.001), state.projection) });
  }, { passive: false });
  window.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    const step = Math.max(0.1, state.fov / 18);
    const [yaw, pitch, roll] = state.look;
    const moves = {
      ArrowLeft: { look: [yaw - step, pitch, roll] },
      ArrowRight: { look: [yaw + step, pitch, roll] },
      ArrowUp: { look: [yaw, Math.min(90, pitch + step), roll] },
      ArrowDown: { look: [yaw, Math.max(-90, pitch - step), roll] },
      "+": { fov: state.fov / 1.1 },
      "=": { fov: state.fov / 1.1 },
      "-": { fov: state.fov * 1.1 },
      _: { fov: state.fov * 1.1 },
    };
    const change = moves[e.key];
    if (!change) return;
    e.preventDefault();
    setState(change);
  });

  // Drag and drop a panorama file anywhere on the page.
  let dragDepth = 0;
  window.addEventListener("dragenter", (e) => { e.preventDefault(); dragDepth++; $("drop").hidden = false; });
  window.addEventListener("dragover", (e) => e.preventDefault());
  window.addEventListener("dragleave", () => { dragDepth = Math.max(0, dragDepth - 1); if (!dragDepth) $("drop").hidden = true; });
  window.addEventListener("drop", (e) => {
    e.preventDefault();
    dragDepth = 0;
    $("drop").hidden = true;
    const f = e.dataTransfer && e.dataTransfer.files[0];
    if (f) openFile(f);
  });
  window.addEventListener("resize", requestFrame);
  // The view's own size changes too when the controls' sheet opens or closes under it.
  new ResizeObserver(requestFrame).observe(canvas);
}

/** Shift-click: move towards what is seen at canvas point (x, y) in CSS pixels (its object-frame direction). */
function headAt(x, y) {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  const rad = Math.PI / 180;
  const f = focalLength(state.projection, w, state.fov * rad);
  const ray = cameraRay(state.projection, x, y, w, h, f);
  if (!ray) return;
  const rot = orientationMatrix(state.look[0] * rad, state.look[1] * rad, state.look[2] * rad);
  const d = restDirection(rotate(rot, ray), motionOf(state));
  setState({ heading: directionAngles(d) });
}

function screenshot() {
  drawNow();
  canvas.toBlob((blob) => {
    if (!blob) { showMessage("screenshot failed"); return; }
    const a = document.createElement("a");
    const name = (panoramaMeta ? panoramaMeta.name.replace(/\.[^.]*$/, "") : "terrell") + `-beta${state.beta}.png`;
    a.href = URL.createObjectURL(blob);
    a.download = name;
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  }, "image/png");
}

// --- phones and tablets -----------------------------------------------------------------------------------

/** The magic window: the device's orientation sets the look (motion.js). */
const magic = new MagicWindow((look) => setState({ look }, { live: true }));

async function toggleMotion() {
  if (magic.active) {
    magic.stop();
  } else {
    try {
      await magic.start(state.look[0]);
    } catch (e) {
      showMessage(`motion: ${e.message}`);
    }
  }
  $("motion").classList.toggle("on", magic.active);
  $("motion").textContent = magic.active ? "stop motion" : "look by moving";
}

/** Narrow screens: the controls are a sheet under the view, closed at first (style.css). */
const NARROW = window.matchMedia("(max-width: 640px)");

// --- the headset -----------------------------------------------------------------------------------------

/** Enter the headset's flight (xr.js) where the desktop view is. */
async function enterVr() {
  try {
    await flight.enter();
    $("vr").textContent = "Exit VR";
  } catch (e) {
    showMessage(`VR: ${e.message}`);
  }
}

/** The headset's session ended: the desktop view as it was, at the speed and heading flown. */
function leftVr(flown) {
  $("vr").textContent = "Enter VR";
  // A runtime may have moved the canvas while it presented (IWER appends it again at the end): put
  // it back first, under the controls.
  if (document.body.firstElementChild !== canvas) document.body.prepend(canvas);
  setState({ beta: flown.beta, heading: flown.heading });
  resizeCanvas();
  requestFrame();
}

// --- test hook --------------------------------------------------------------------------------------

const hook = {
  ready: null,
  /** Milliseconds from the start of the page's script to each step of its start (site, shaders,
   * panorama, tables, first_frame): what benchmarks/bench_viewer.py reports. */
  timings: {},
  lastFrameMs: NaN,
  state: () => JSON.parse(JSON.stringify(state)),
  setState: (partial) => setState(partial),
  /** Render the current state now (after any table fetch it needs); resolves to the frame time (ms). */
  renderNow: async () => {
    await hook.ready;
    await ensureTables();
    await ensureSky();
    if (skyError) throw skyError;
    resizeCanvas();
    renderer.render(state);
    if (renderer.lastGlError) throw new Error(`WebGL error 0x${renderer.lastGlError.toString(16)}`);
    hook.lastFrameMs = renderer.lastFrameMs;
    updateHud();
    return renderer.lastFrameMs;
  },
  readPixels: () => renderer.readPixels(),
  /** A tiled panorama's streaming (tiles.js TileSet.report: the last plan's cell levels and wanted
   * tiles, every fetch started, what is resident and in flight), or null for an ordinary panorama. */
  tiles: () => (renderer.tileSet ? renderer.tileSet.report() : null),
  /** Drop every resident tile and the log of fetches (a cold start of the streaming). */
  resetTiles: () => { if (renderer.tileSet) renderer.tileSet.reset(); requestFrame(); },
  /** Fix the drawing-buffer size (pixels), or follow the window again with null. */
  setCanvasSize: (w, h) => { fixedSize = w ? [w, h] : null; resizeCanvas(); requestFrame(); },
  exposureEv: () => renderer.lastExposureEv,
  info: () => ({
    maxTextureSize: renderer.maxTextureSize,
    anisotropy: !!renderer.aniso,
    timerQuery: !!renderer.timer,
    panorama: panoramaMeta,
    tables: renderer.tables ? { spectrum: renderer.tables.spectrum, code: renderer.tables.code, range: renderer.tables.range } : null,
    site: site ? { panorama: site.description.panorama, upload: site.description.upload, defaults: site.description.defaults } : null,
    sky: renderer.sky ? { stars: renderer.sky.count, floatBlend: !!renderer.floatBlend } : null,
    renderer: (() => {
      const gl = renderer.gl;
      const ext = gl.getExtension("WEBGL_debug_renderer_info");
      return ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
    })(),
  }),
};
/** The headset's flight, for the tests and benchmarks (xr.js Flight). */
hook.xr = {
  supported: () => Flight.supported(),
  enter: () => enterVr(),
  exit: () => flight.exit(),
  active: () => Boolean(flight && flight.session),
  state: () => (flight ? flight.currentState() : null),
  /** Each eye's pixels (base64 RGBA, rows bottom-up) and view at the next frame. */
  capture: async () => {
    const shot = await flight.capture();
    if (!shot) return null;
    const b64 = (bytes) => { let s = ""; for (let i = 0; i < bytes.length; i += 8192) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 8192)); return btoa(s); };
    return { ...shot, views: shot.views.map((v) => ({ ...v, pixels: b64(v.pixels) })) };
  },
  frames: () => (flight ? flight.frames.slice() : []),
  setHud: (on) => { flight.showHud = on; },
  setMeasure: (on) => { flight.measure = on; },
  hudText: () => (flight ? flight.hudText : ""),
};
window.terrell = hook;

async function main() {
  const started = performance.now();
  const mark = (name) => { hook.timings[name] = performance.now() - started; };
  buildControls();
  bindControls();
  syncControls();
  updateHud();
  $("motion").hidden = !MagicWindow.available();
  if (NARROW.matches) $("panel").classList.add("collapsed");
  renderer = new Renderer(canvas);
  renderer.onTiles = requestFrame; // a tile arrived: draw again, sharper
  flight = new Flight(renderer, { state: () => state, ensureTables: (wanted) => ensureTables(wanted), ensureSky: () => ensureSky(), onEnd: leftVr });
  Flight.supported().then((offered) => { $("vr").hidden = !offered; });
  [site] = await Promise.all([Site.load().then((s) => { mark("site"); return s; }), renderer.init().then(() => mark("shaders"))]);
  // The site's initial state, which the URL's own query overrides.
  setDefaults(site.description.defaults);
  state = queryToState(location.search);
  setState({});
  showPanorama(await site.panorama(site.description.panorama, renderer.maxTextureSize));
  mark("panorama");
  await ensureTables();
  await ensureSky();
  mark("tables");
  drawNow();
  mark("first_frame");
}

hook.ready = main().catch((e) => {
  showMessage(`terrell viewer: ${e.message}`);
  throw e;
});
