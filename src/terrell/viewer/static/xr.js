// WebXR: the flight in a headset. An immersive-vr session in a seated ("local") reference space; each
// eye's view is rendered by the page's own shaders (renderer.js) with that eye's pose and frustum. The
// panorama is at infinity, so only each eye's orientation matters, not its position: no parallax.
//
//   head orientation → the look (and the heading, unless it is locked), as dragging does on the desktop;
//   thumbstick forward/back and the triggers (right faster, left slower) → the rapidity, eased;
//   A or X → lock or unlock the heading (locking keeps the direction of motion as it is);
//   squeeze → head towards what the controller points at (shift-click's VR twin);
//   a small HUD quad below the view, fixed in the room: β, γ and D ahead and behind.
//
// Comfort: speed changes are eased, nothing turns the view but the head, the reference space is seated.
// Per frame the CPU computes each eye's uniforms and reads the controllers; tables are fetched only when
// the speed leaves the loaded range (asynchronously, the frame keeps the tables it has), automatic
// exposure is measured a few times a second and eased.
//
// Axes (docs/design.md §1): WebXR's spaces are right-handed with −z forward; terrell's camera and world
// have x right, y up, z forward. A WebXR rotation R (view → reference space) is terrell's F·R·F with
// F = diag(1, 1, −1), turned by the yaw the desktop view had when the session began.

import {
  MAX_BETA, PROJECTION_CODES, directionAngles, frustumCamera, gammaOf, matmul, motionOf, normaliseState,
  orientationAngles, orientationMatrix, restDirection,
} from "./state.js";

/** Rapidity per second at full thumbstick or trigger. */
const RAPIDITY_PER_S = 1.0;
/** Time constant (s) of the easing of the rapidity towards its target. */
const EASE_S = 0.35;
/** Thumbstick values below this are noise (a resting stick reads ±0.05). */
const DEAD_ZONE = 0.15;
/** How often (ms) automatic exposure is measured in VR, and the time constant (s) of its easing. */
const AUTO_EXPOSURE_EVERY_MS = 250;
const EXPOSURE_EASE_S = 0.5;
/** The HUD quad in the seated space, metres: its centre (below and ahead of the head's start), size, tilt. */
const HUD_CENTRE = [0, -0.38, -1.0];
const HUD_SIZE = [0.56, 0.14];
const HUD_TILT_RAD = 0.35;
/** The HUD's texture, pixels. */
const HUD_PIXELS = [512, 128];
/** xr-standard gamepad: trigger, squeeze, thumbstick y, the A/X button. */
const TRIGGER = 0, A_BUTTON = 4, STICK_Y = 3;

const MAX_RAPIDITY = Math.atanh(MAX_BETA);
const rad = (deg) => (deg * Math.PI) / 180;

/** WebXR's unit quaternion (x, y, z, w) as a row-major rotation matrix. */
export function quaternionMatrix({ x, y, z, w }) {
  return [
    [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
  ];
}

/** terrell's camera → world rotation of a WebXR orientation, turned by `yaw` (radians): Y(yaw)·F·R·F. */
export function terrellRotation(orientation, yaw) {
  const r = quaternionMatrix(orientation);
  const f = [1, 1, -1];
  const flipped = r.map((row, i) => row.map((v, j) => f[i] * v * f[j]));
  return matmul(orientationMatrix(yaw, 0, 0), flipped);
}

/** The tangents [left, right, up, down] of a WebGL (column-major) projection matrix's frustum. */
export function frustumTangents(m) {
  return [-(1 - m[8]) / m[0], (1 + m[8]) / m[0], (1 + m[9]) / m[5], -(1 - m[9]) / m[5]];
}

export class Flight {
  /**
   * @param renderer  the page's Renderer
   * @param hooks     {state(): the desktop state, ensureTables(state), ensureSky(): start loading what
   *                  a state needs, onEnd(state): called with the flight's state when the session ends}
   */
  constructor(renderer, hooks) {
    this.renderer = renderer;
    this.hooks = hooks;
    this.session = null;
    this.frames = [];       // [callback interval ms, render ms, rapidity] of recent frames
    this.measure = false;   // wait for the GPU each frame (benchmarks), so render ms is real
    this.showHud = true;
    this.captures = [];     // pending test read-backs
  }

  /** Whether this browser offers immersive VR. */
  static async supported() {
    try {
      return Boolean(navigator.xr) && (await navigator.xr.isSessionSupported("immersive-vr"));
    } catch {
      return false;
    }
  }

  /** Start the session (from a user's click): the flight starts where the desktop view is. */
  async enter() {
    const gl = this.renderer.gl;
    const session = await navigator.xr.requestSession("immersive-vr", { requiredFeatures: ["local"] });
    try {
      await gl.makeXRCompatible();
      this.layer = new XRWebGLLayer(session, gl);
      session.updateRenderState({ baseLayer: this.layer });
      this.space = await session.requestReferenceSpace("local");
    } catch (e) {
      await session.end().catch(() => {});
      throw e;
    }
    const desktop = this.hooks.state();
    this.state = normaliseState({}, desktop);
    this.yaw = rad(desktop.look[0]);
    this.rapidity = Math.atanh(Math.min(desktop.beta, MAX_BETA));
    this.target = this.rapidity;
    this.exposure = typeof desktop.exposure === "number" ? desktop.exposure : null;
    this.lastExposureAt = -Infinity;
    this.lastTime = null;
    this.buttons = new Map();
    this.hudText = "";
    this.frames = [];
    this.session = session;
    session.addEventListener("squeezestart", (event) => this._headTowards(event));
    session.addEventListener("end", () => this._ended());
    session.requestAnimationFrame((t, f) => this._frame(t, f));
  }

  /** End the session (the page's "Exit VR", or a test). */
  async exit() {
    if (this.session) await this.session.end();
  }

  /** The flight's state now (the page's names), with the head's look. */
  currentState() {
    return this.state ? JSON.parse(JSON.stringify(this.state)) : null;
  }

  /** Each eye's pixels and view at the next frame: [{eye, viewport, pixels (RGBA rows bottom-up),
   * look_deg, tangents}] and the state rendered. */
  capture() {
    return new Promise((resolve) => this.captures.push(resolve));
  }

  // --- the frame -------------------------------------------------------------------------------

  _frame(time, frame) {
    const session = frame.session;
    session.requestAnimationFrame((t, f) => this._frame(t, f));
    const pose = frame.getViewerPose(this.space);
    if (!pose) return;
    const dt = this.lastTime === null ? 0 : Math.min(0.1, (time - this.lastTime) / 1000);
    const interval = this.lastTime === null ? NaN : time - this.lastTime;
    this.lastTime = time;
    this._readControllers(frame, dt);
    // Ease the rapidity towards its target: no jolt, however fast the stick moves.
    this.rapidity += (this.target - this.rapidity) * (1 - Math.exp(-dt / EASE_S));
    if (Math.abs(this.target - this.rapidity) < 1e-6) this.rapidity = this.target;
    const head = terrellRotation(pose.transform.orientation, this.yaw);
    this.state = normaliseState({ beta: Number(Math.tanh(this.rapidity).toPrecision(12)), look: orientationAngles(head) }, this.state);
    const state = this.state;
    const views = pose.views.map((view) => {
      const viewport = this.layer.getViewport(view);
      const tangents = frustumTangents(view.projectionMatrix);
      return {
        eye: view.eye,
        rotation: terrellRotation(view.transform.orientation, this.yaw),
        camera: frustumCamera(tangents, viewport.width, viewport.height),
        projectionCode: PROJECTION_CODES.perspective,
        viewport: [viewport.x, viewport.y, viewport.width, viewport.height],
        key: `xr-${view.eye}`,
        tangents,
        view,
      };
    });
    // Tables for a speed beyond the loaded range come while the frame goes on with the loaded ones;
    // a sky not yet loaded comes while the frames go on without it.
    if (!this.renderer.tablesServe(state)) this.hooks.ensureTables(state);
    const shown = this.renderer.skyServes(state) ? state : { ...state, stars: null, cmb: false };
    if (shown !== state) this.hooks.ensureSky();
    const started = performance.now();
    const exposureEv = this._exposure(shown, views[0], time, dt);
    this.renderer.render(shown, { views, framebuffer: this.layer.framebuffer, exposureEv, sync: this.measure });
    if (this.showHud) this._drawHud(state, views);
    const gl = this.renderer.gl;
    if (this.captures.length) {
      const shots = views.map((v) => {
        const [x, y, w, h] = v.viewport;
        const pixels = new Uint8Array(w * h * 4);
        gl.bindFramebuffer(gl.FRAMEBUFFER, this.layer.framebuffer);
        gl.readPixels(x, y, w, h, gl.RGBA, gl.UNSIGNED_BYTE, pixels);
        return { eye: v.eye, viewport: v.viewport, pixels, look_deg: orientationAngles(v.rotation), tangents: v.tangents };
      });
      const rendered = JSON.parse(JSON.stringify(shown));
      for (const resolve of this.captures.splice(0)) resolve({ state: rendered, exposure: exposureEv, views: shots });
    }
    if (this.measure) {
      gl.finish();
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array(4));
    }
    this.frames.push([interval, performance.now() - started, this.rapidity]);
    if (this.frames.length > 600) this.frames.shift();
    // Leave the layer's framebuffer bound and no scissor: the runtime clears what is bound next frame.
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.layer.framebuffer);
  }

  /** The exposure of this frame: fixed, or automatic measured a few times a second and eased. A sky
   * coming or going changes the scale by the panorama's radiance (~25 EV): measured anew, not eased. */
  _exposure(state, view, time, dt) {
    if (state.exposure !== "auto") return state.exposure;
    const scene = `${state.stars !== null || state.cmb} ${state.effects} ${state.spectrum}`;
    if (scene !== this.exposureScene) this.exposure = null;
    this.exposureScene = scene;
    if (time - this.lastExposureAt >= AUTO_EXPOSURE_EVERY_MS || this.exposure === null) {
      const [, , w, h] = view.viewport;
      const measured = this.renderer.autoExposureEv(state, w / h, view);
      this.exposure = this.exposure === null ? measured : this.exposure + (measured - this.exposure) * (1 - Math.exp(-dt / EXPOSURE_EASE_S));
      this.lastExposureAt = time;
    }
    return this.exposure;
  }

  // --- controllers -----------------------------------------------------------------------------

  _readControllers(frame, dt) {
    let push = 0;
    for (const source of frame.session.inputSources) {
      const pad = source.gamepad;
      if (!pad) continue;
      const stick = pad.axes[STICK_Y];
      if (typeof stick === "number" && Math.abs(stick) > DEAD_ZONE) push -= stick; // forward is −y
      const trigger = pad.buttons[TRIGGER] ? pad.buttons[TRIGGER].value : 0;
      push += source.handedness === "left" ? -trigger : trigger;
      // A (right) or X (left): lock or unlock the heading, once per press.
      const pressed = Boolean(pad.buttons[A_BUTTON] && pad.buttons[A_BUTTON].pressed);
      const key = `${source.handedness}`;
      if (pressed && !this.buttons.get(key)) this._toggleHeading();
      this.buttons.set(key, pressed);
    }
    this.target = Math.min(MAX_RAPIDITY, Math.max(0, this.target + push * RAPIDITY_PER_S * dt));
  }

  _toggleHeading() {
    // Locking keeps the direction of motion as it is: along the head's look.
    const heading = this.state.heading ? null : [this.state.look[0], this.state.look[1]];
    this.state = normaliseState({ heading }, this.state);
  }

  /** Squeeze: move towards what the controller points at (its aim's object-frame direction). */
  _headTowards(event) {
    const pose = event.frame.getPose(event.inputSource.targetRaySpace, this.space);
    if (!pose) return;
    const aim = terrellRotation(pose.transform.orientation, this.yaw);
    const seen = [aim[0][2], aim[1][2], aim[2][2]];
    const d = restDirection(seen, motionOf(this.state));
    this.state = normaliseState({ heading: directionAngles(d) }, this.state);
  }

  _ended() {
    const state = this.state;
    this.session = null;
    this.layer = null;
    for (const resolve of this.captures.splice(0)) resolve(null);
    this.hooks.onEnd(state);
  }

  // --- the HUD ---------------------------------------------------------------------------------

  _drawHud(state, views) {
    const gl = this.renderer.gl;
    if (!this.hud) this.hud = this._makeHud();
    const text = hudText(state);
    if (text !== this.hudText) {
      const { canvas, context } = this.hud;
      context.clearRect(0, 0, canvas.width, canvas.height);
      context.fillStyle = "rgba(0, 0, 0, 0.6)";
      context.fillRect(0, 0, canvas.width, canvas.height);
      context.fillStyle = "#eee";
      context.font = "30px system-ui, sans-serif";
      text.split("\n").forEach((line, k) => context.fillText(line, 18, 44 + 42 * k));
      gl.activeTexture(gl.TEXTURE0);
      gl.bindTexture(gl.TEXTURE_2D, this.hud.texture);
      gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA, gl.RGBA, gl.UNSIGNED_BYTE, canvas);
      this.hudText = text;
    }
    gl.useProgram(this.hud.program);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.hud.texture);
    gl.uniform1i(this.hud.uniforms.hud, 0);
    gl.bindVertexArray(this.renderer.vao);
    for (const v of views) {
      const [x, y, w, h] = v.viewport;
      gl.bindFramebuffer(gl.FRAMEBUFFER, this.layer.framebuffer);
      gl.viewport(x, y, w, h);
      // Clip space of the quad's corners: projection · view⁻¹ · model (the quad is in the seated space).
      gl.uniformMatrix4fv(this.hud.uniforms.transform, false, multiply(v.view.projectionMatrix, multiply(v.view.transform.inverse.matrix, hudModel())));
      gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
    }
    gl.disable(gl.BLEND);
  }

  _makeHud() {
    const gl = this.renderer.gl;
    const canvas = document.createElement("canvas");
    [canvas.width, canvas.height] = HUD_PIXELS;
    const context = canvas.getContext("2d");
    const texture = gl.createTexture();
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    const { program, uniforms } = this.renderer._program(this.renderer.shaderTexts["hud.vert.glsl"], this.renderer.shaderTexts["hud.frag.glsl"]);
    return { canvas, context, texture, program, uniforms };
  }
}

/** The HUD's lines: the speed and what it does to the light ahead and behind. */
export function hudText(state) {
  const b = state.beta;
  const eta = Math.atanh(b);
  const fmt = (x) => (x >= 1e4 || x < 1e-3 ? x.toExponential(2) : Number(x.toPrecision(4)).toString());
  const heading = state.heading ? "heading locked" : "heading: along the view";
  return `β ${b >= 0.99 ? b.toFixed(6) : fmt(b)}   γ ${fmt(gammaOf(b))}   ${heading}\nD ahead ${fmt(Math.exp(-eta))}   behind ${fmt(Math.exp(eta))}`;
}

/** The HUD quad's model matrix (column-major): a unit square scaled to HUD_SIZE, tilted, at HUD_CENTRE. */
function hudModel() {
  const [sx, sy] = HUD_SIZE;
  const c = Math.cos(HUD_TILT_RAD), s = Math.sin(HUD_TILT_RAD);
  // Turned about x so that its face looks up at the head above and behind it: its normal (0, sin, cos),
  // its up (0, cos, −sin).
  return new Float32Array([sx, 0, 0, 0, 0, sy * c, -sy * s, 0, 0, s, c, 0, ...HUD_CENTRE, 1]);
}

/** a · b of column-major 4×4 matrices. */
function multiply(a, b) {
  const out = new Float32Array(16);
  for (let col = 0; col < 4; col++) {
    for (let row = 0; row < 4; row++) {
      let sum = 0;
      for (let k = 0; k < 4; k++) sum += a[k * 4 + row] * b[col * 4 + k];
      out[col * 4 + row] = sum;
    }
  }
  return out;
}
