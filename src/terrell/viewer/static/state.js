// The viewer's state, its URL form and the view geometry (same names and units as the CLI:
// `terrell render --beta --look --heading --fov --effects --spectrum --exposure --tonemap --projection`).
// Conventions of docs/design.md §1: y up, z forward (yaw 0), x right (yaw +90°); angles in degrees here.

import { OPTIONS } from "./options.js";

// Every choice, code, default and range is terrell's own (terrell.options, served as options.js).
const MENUS = OPTIONS.menus;
export const EFFECTS = MENUS.effects.choices;
export const SPECTRA = MENUS.spectrum.choices;
export const TONEMAPS = MENUS.tonemap.choices;
export const PROJECTIONS = MENUS.projection.choices;
export const SAMPLINGS = MENUS.sampling.choices;

/** Radiance exponent of each effect: L' = D^power · L. */
export const RADIANCE_POWER = OPTIONS.radiance_power;
/** Effects that shift colour through a spectral model. */
export const SHIFTS_COLOUR = OPTIONS.shifts_colour;
export const TONEMAP_CODES = OPTIONS.codes.tonemap;
export const SAMPLING_CODES = OPTIONS.codes.sampling;
export const COLOUR_CODES = OPTIONS.codes.colour;
/** The viewer's projections' codes: its fisheye is the equidistant one. */
export const PROJECTION_CODES = {
  perspective: OPTIONS.codes.projection.perspective,
  equirect: OPTIONS.codes.projection.equirect,
  fisheye: OPTIONS.codes.projection["fisheye-equidistant"],
};

/** Largest speed the controls reach. */
export const MAX_BETA = OPTIONS.max_beta;

/** The sky: its frames (ICRS → world matrices, terrell.sky.celestial) and the default radiance of a
 * panorama value of 1 (W·m⁻²·sr⁻¹·nm⁻¹, terrell.options.DEFAULT_PANORAMA_RADIANCE). */
export const SKY = OPTIONS.sky;
export const SKY_FRAMES = Object.keys(OPTIONS.sky.frames);

/** True if the state adds a sky (stars or the CMB) to the panorama. */
export function skyOn(state) {
  return state.stars !== null || state.cmb;
}

/** True if the state's effects shift colour (they need the colour tables). */
export function shiftsColour(state) {
  return SHIFTS_COLOUR.includes(state.effects);
}

/** terrell's own defaults (terrell.options, options.js). */
function terrellDefaults() {
  return {
    beta: OPTIONS.defaults.beta,
    look: [0, 0, 0],
    heading: null, // null: along the view
    fov: OPTIONS.defaults.fov_deg,
    effects: MENUS.effects.default,
    spectrum: MENUS.spectrum.default,
    exposure: OPTIONS.defaults.exposure_ev, // EV, or "auto"
    tonemap: MENUS.tonemap.default,
    projection: MENUS.projection.default,
    sampling: MENUS.sampling.default,
    // The sky (terrell render --stars [MAG] --cmb --sky-frame --sky-rotation --panorama-radiance):
    // stars null (none), "all", or the faintest magnitude seen; the CMB on or off.
    stars: null,
    cmb: false,
    sky_frame: SKY_FRAMES[0],
    sky_rotation: null, // null or [yaw, pitch, roll] in degrees
    panorama_radiance: OPTIONS.default_panorama_radiance,
  };
}

/** The site's initial state (site.json "defaults", over terrell's), or null before the site is read. */
let siteDefaults = null;

/** Take the site's initial state: a partial state as a URL's query gives it (`terrell export --beta 0.9`). */
export function setDefaults(partial) {
  siteDefaults = normaliseState(partial, terrellDefaults());
}

/** The state a page starts in, and goes back to on "reset": the site's defaults, else terrell's. */
export function defaultState() {
  if (!siteDefaults) return terrellDefaults();
  const d = siteDefaults;
  return { ...d, look: [...d.look], heading: d.heading ? [...d.heading] : null, sky_rotation: d.sky_rotation ? [...d.sky_rotation] : null };
}

const num = (s) => {
  if (s === null || s === undefined || String(s).trim() === "") return NaN;
  return Number(s);
};

function numbers(text, count) {
  const parts = String(text).split(",").map(num);
  if (parts.length !== count || !parts.every(Number.isFinite)) return null;
  return parts;
}

/** Wrap an angle in degrees to (−180, 180]. */
export function wrapDegrees(a) {
  let w = ((a + 180) % 360 + 360) % 360 - 180;
  if (w === -180) w = 180;
  return w;
}

/** A valid, normalised copy of a (partial) state merged onto `base`. Invalid fields keep `base`'s. */
export function normaliseState(partial, base = defaultState()) {
  const s = { ...base, look: [...base.look], heading: base.heading ? [...base.heading] : null, sky_rotation: base.sky_rotation ? [...base.sky_rotation] : null };
  const p = partial || {};
  if (p.beta !== undefined) {
    const b = Number(p.beta);
    if (Number.isFinite(b)) s.beta = Math.min(Math.max(b, 0), MAX_BETA);
  }
  if (p.look !== undefined) {
    const l = Array.isArray(p.look) ? p.look.map(Number) : numbers(p.look, 3);
    if (l && l.length === 3 && l.every(Number.isFinite)) s.look = [wrapDegrees(l[0]), Math.min(Math.max(l[1], -90), 90), wrapDegrees(l[2])];
  }
  if (p.heading !== undefined) {
    if (p.heading === null || p.heading === "" || p.heading === "view") s.heading = null;
    else {
      const h = Array.isArray(p.heading) ? p.heading.map(Number) : numbers(p.heading, 2);
      if (h && h.length === 2 && h.every(Number.isFinite)) s.heading = [wrapDegrees(h[0]), Math.min(Math.max(h[1], -90), 90)];
    }
  }
  if (p.fov !== undefined) {
    const f = Number(p.fov);
    if (Number.isFinite(f) && f > 0) s.fov = f;
  }
  for (const [key, choices] of [["effects", EFFECTS], ["spectrum", SPECTRA], ["tonemap", TONEMAPS], ["projection", PROJECTIONS], ["sampling", SAMPLINGS]]) {
    if (p[key] !== undefined && choices.includes(p[key])) s[key] = p[key];
  }
  if (p.exposure !== undefined) {
    if (p.exposure === "auto") s.exposure = "auto";
    else {
      const e = num(p.exposure);
      if (Number.isFinite(e) && Math.abs(e) <= OPTIONS.max_exposure_ev) s.exposure = e;
    }
  }
  if (p.stars !== undefined) {
    if (p.stars === null || p.stars === false || p.stars === "" || p.stars === "off") s.stars = null;
    else if (p.stars === true || p.stars === "all") s.stars = "all";
    else {
      const m = num(p.stars);
      if (Number.isFinite(m)) s.stars = m;
    }
  }
  if (p.cmb !== undefined) {
    if ([true, "1", "true", "on"].includes(p.cmb)) s.cmb = true;
    else if ([false, "0", "false", "off", ""].includes(p.cmb)) s.cmb = false;
  }
  if (p.sky_frame !== undefined && SKY_FRAMES.includes(p.sky_frame)) s.sky_frame = p.sky_frame;
  if (p.sky_rotation !== undefined) {
    if (p.sky_rotation === null || p.sky_rotation === "") s.sky_rotation = null;
    else {
      const r = Array.isArray(p.sky_rotation) ? p.sky_rotation.map(Number) : numbers(p.sky_rotation, 3);
      if (r && r.length === 3 && r.every(Number.isFinite)) s.sky_rotation = r;
    }
  }
  if (p.panorama_radiance !== undefined) {
    const r = num(p.panorama_radiance);
    if (Number.isFinite(r) && r > 0) s.panorama_radiance = r;
  }
  s.fov = clampFov(s.fov, s.projection);
  return s;
}

/** The fov range of each projection's controls, in degrees (terrell.options.MAX_FOV_DEG). */
export function clampFov(fov, projection) {
  const [lo, hi] = OPTIONS.fov_range_deg[projection === "fisheye" ? "fisheye" : "perspective"];
  return Math.min(Math.max(fov, lo), hi);
}

const round = (x, digits) => Number(x.toFixed(digits)).toString();

/** The URL query of a state: beta, and what differs from the page's defaults (the site's), with
 * "off", "0", "view" or "" for a sky, heading or rotation the defaults have and the state has not. */
export function stateToQuery(state) {
  const d = defaultState();
  const q = new URLSearchParams();
  const angles = (a) => a.map((v) => round(v, 4)).join(",");
  const same = (a, b) => (a === null || b === null ? a === b : a.every((v, i) => v === b[i]));
  q.set("beta", String(state.beta));
  if (!same(state.look, d.look)) q.set("look", angles(state.look));
  if (!same(state.heading, d.heading)) q.set("heading", state.heading ? angles(state.heading) : "view");
  if (state.fov !== d.fov) q.set("fov", round(state.fov, 4));
  for (const key of ["effects", "spectrum", "exposure", "tonemap", "projection", "sampling"]) {
    if (state[key] !== d[key]) q.set(key, String(state[key]));
  }
  if (state.stars !== d.stars) q.set("stars", state.stars === null ? "off" : String(state.stars));
  if (state.cmb !== d.cmb) q.set("cmb", state.cmb ? "1" : "0");
  if (state.sky_frame !== d.sky_frame) q.set("sky_frame", state.sky_frame);
  if (!same(state.sky_rotation, d.sky_rotation)) q.set("sky_rotation", state.sky_rotation ? angles(state.sky_rotation) : "");
  if (state.panorama_radiance !== d.panorama_radiance) q.set("panorama_radiance", String(state.panorama_radiance));
  return q.toString().replaceAll("%2C", ",");
}

/** The state a URL query describes (missing or invalid fields: defaults). */
export function queryToState(search) {
  const q = new URLSearchParams(search);
  const partial = {};
  for (const key of ["beta", "look", "heading", "fov", "effects", "spectrum", "exposure", "tonemap", "projection", "sampling",
    "stars", "cmb", "sky_frame", "sky_rotation", "panorama_radiance"]) {
    if (q.has(key)) partial[key] = q.get(key);
  }
  return normaliseState(partial, defaultState());
}

// --- view geometry: projections/camera.py, render/renderer.py -----------------------------------

const rad = (deg) => (deg * Math.PI) / 180;

/** Camera → world rotation R_y(yaw)·R_x(−pitch)·R_z(−roll), radians; row-major 3×3 (orientation_matrix). */
export function orientationMatrix(yaw, pitch, roll = 0) {
  const cy = Math.cos(yaw), sy = Math.sin(yaw);
  const cp = Math.cos(-pitch), sp = Math.sin(-pitch);
  const cr = Math.cos(-roll), sr = Math.sin(-roll);
  const ry = [[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]];
  const rx = [[1, 0, 0], [0, cp, -sp], [0, sp, cp]];
  const rz = [[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]];
  return matmul(matmul(ry, rx), rz);
}

/** (yaw, pitch, roll) in degrees of a row-major camera → world rotation: the inverse of
 * orientationMatrix (projections/camera.py orientation_angles; straight up or down, yaw 0). */
export function orientationAngles(m) {
  const forward = [m[0][2], m[1][2], m[2][2]];
  const yaw = Math.hypot(forward[0], forward[2]) > 1e-15 ? Math.atan2(forward[0], forward[2]) : 0;
  const pitch = Math.asin(Math.max(-1, Math.min(1, forward[1])));
  const base = orientationMatrix(yaw, pitch, 0);
  // baseᵀ·m: what is left is the roll about the forward axis.
  const rest00 = base[0][0] * m[0][0] + base[1][0] * m[1][0] + base[2][0] * m[2][0];
  const rest01 = base[0][0] * m[0][1] + base[1][0] * m[1][1] + base[2][0] * m[2][1];
  return [(yaw * 180) / Math.PI, (pitch * 180) / Math.PI, (Math.atan2(rest01, rest00) * 180) / Math.PI];
}

export function matmul(a, b) {
  const out = [[0, 0, 0], [0, 0, 0], [0, 0, 0]];
  for (let i = 0; i < 3; i++) for (let j = 0; j < 3; j++) for (let k = 0; k < 3; k++) out[i][j] += a[i][k] * b[k][j];
  return out;
}

/** Unit view direction of yaw and pitch (radians): (cos θ sin ψ, sin θ, cos θ cos ψ). */
export function forwardVector(yaw, pitch) {
  return [Math.cos(pitch) * Math.sin(yaw), Math.sin(pitch), Math.cos(pitch) * Math.cos(yaw)];
}

/** Yaw and pitch in degrees of a direction. */
export function directionAngles(d) {
  const n = Math.hypot(d[0], d[1], d[2]);
  return [(Math.atan2(d[0], d[2]) * 180) / Math.PI, (Math.asin(Math.min(Math.max(d[1] / n, -1), 1)) * 180) / Math.PI];
}

/** ICRS → world of a state's sky: its frame's matrix turned by sky_rotation (terrell.sky.celestial.sky_to_world). */
export function skyToWorld(state) {
  const frame = SKY.frames[state.sky_frame];
  if (!state.sky_rotation) return frame;
  return matmul(orientationMatrix(...state.sky_rotation.map(rad)), frame);
}

/**
 * How the shaders see a state: its camera → world rotation (row-major), its intrinsics
 * [f_x, f_y, p_x, p_y] in pixels for a `width` × `height` image (projections/camera.py
 * camera_intrinsics: square pixels, the principal point at the centre) and its projection's code.
 */
export function viewOf(state, width, height) {
  const f = focalLength(state.projection, width, rad(state.fov));
  return {
    rotation: orientationMatrix(rad(state.look[0]), rad(state.look[1]), rad(state.look[2])),
    camera: [f, f, 0.5 * width, 0.5 * height],
    projectionCode: PROJECTION_CODES[state.projection],
  };
}

/** A view (with its `viewport`) for an image of another size, the same angles: an exposure preview's. */
export function scaledView(view, width, height) {
  const [, , w, h] = view.viewport;
  const [fx, fy, px, py] = view.camera;
  const sx = width / w, sy = height / h;
  return { ...view, camera: [fx * sx, fy * sy, px * sx, py * sy] };
}

/**
 * The intrinsics of an off-axis frustum over a `width` × `height` image (projections/camera.py
 * camera_intrinsics): the tangents of its left, right, up and down edges (left and down negative).
 */
export function frustumCamera([tanLeft, tanRight, tanUp, tanDown], width, height) {
  const fx = width / (tanRight - tanLeft);
  const fy = height / (tanUp - tanDown);
  return [fx, fy, -fx * tanLeft, fy * tanUp];
}

/** Focal length in pixels for a horizontal field of view (radians) over `width` pixels. */
export function focalLength(projection, width, fov) {
  if (projection === "perspective") return (0.5 * width) / Math.tan(0.5 * fov);
  if (projection === "fisheye") return (0.5 * width) / (0.5 * fov);
  return 1.0;
}

/** The motion as the shader reads it (terrell.physics.boost.Velocity): the unit heading, β, 1 − β
 * from the rapidity (2/(e^{2η} + 1): no cancellation, as float32 1 − β would have) and γ = cosh η. */
export function motionOf(state) {
  const [yaw, pitch] = state.heading ? state.heading : state.look;
  const eta = Math.atanh(state.beta);
  return {
    heading: forwardVector(rad(yaw), rad(pitch)),
    speed: state.beta,
    oneMinusSpeed: 2 / (Math.exp(2 * eta) + 1),
    gamma: Math.cosh(eta),
  };
}

/** The CMB's radiance about the apex, [θ_e, θ_R] in radians: the angle over which it falls by e and
 * the angle at which it falls to SKY.apex.reach of its peak; [0, 0] where nothing changes with D
 * (render/apex.py apex_sampling, for the CMB's temperature). */
export function apexSampling(state) {
  const power = RADIANCE_POWER[state.effects];
  const shifts = shiftsColour(state);
  if (!(state.beta > 0) || !(shifts || power !== 0)) return [0, 0];
  // D = γ(1 − β) + γβ(1 − cos θ), with the motion's exact 1 − β.
  const { speed, oneMinusSpeed, gamma } = motionOf(state);
  const logRadiance = (theta) => {
    const logDoppler = Math.log(gamma * (oneMinusSpeed + speed * 2 * Math.sin(0.5 * theta) ** 2));
    return shifts ? logPlanck(SKY.apex.reference_nm, SKY.cmb_temperature_k * Math.exp(-logDoppler)) : power * logDoppler;
  };
  const peak = logRadiance(0);
  return [fallsTo(logRadiance, peak - 1), fallsTo(logRadiance, peak + Math.log(SKY.apex.reach))];
}

/** The angle in [0, π] at which the decreasing `logRadiance` reaches `level` (π if it never does). */
function fallsTo(logRadiance, level) {
  if (logRadiance(Math.PI) >= level) return Math.PI;
  let low = 0, high = Math.PI;
  for (let k = 0; k < SKY.apex.bisection_steps; k++) {
    const middle = 0.5 * (low + high);
    if (logRadiance(middle) > level) low = middle;
    else high = middle;
  }
  return high;
}

/** ln B_λ (W·m⁻²·sr⁻¹·nm⁻¹) with no overflow (colour/blackbody.py log_planck_scalar, its constants from OPTIONS.sky). */
function logPlanck(wavelengthNm, temperatureK) {
  const x = SKY.radiation_c2_nm_k / (wavelengthNm * temperatureK);
  const logEm1 = x > 1 ? x + Math.log(-Math.expm1(-x)) : Math.log(Math.expm1(x));
  return SKY.log_radiation_c1 - 5 * Math.log(wavelengthNm) - logEm1;
}

export function gammaOf(beta) {
  return 1 / Math.sqrt(1 - beta * beta);
}

/** The Doppler factors a camera with speed β sees: [e^{−η}, e^{η}] = [γ(1 − β), γ(1 + β)], from the
 * rapidity η = artanh β, so nothing cancels (terrell.physics.boost.Velocity.doppler_range). */
export function dopplerRange(beta) {
  const eta = Math.atanh(beta);
  return [Math.exp(-eta), Math.exp(eta)];
}

/** Object-frame view direction of a unit observer-frame one d for a motion of motionOf, in the split
 * form that cancels at no speed (physics/kernels.py rest_direction_scalar, common.glsl's): with
 * u = 1 − n·d = |d − n|²/2 and q = 1 − β n·d = (1 − β) + βu, d_∥ = ((1 − β) − u)/q, d_⊥ = d′_⊥/(γq). */
export function restDirection(d, motion) {
  const n = motion.heading;
  const e0 = d[0] - n[0], e1 = d[1] - n[1], e2 = d[2] - n[2];
  const u = 0.5 * (e0 * e0 + e1 * e1 + e2 * e2);
  const c = 1 - u;
  const q = motion.oneMinusSpeed + motion.speed * u;
  const along = (motion.oneMinusSpeed - u) / q;
  const across = 1 / (motion.gamma * q);
  return [0, 1, 2].map((k) => (d[k] - c * n[k]) * across + along * n[k]);
}

/** Camera-space ray through image point (x, y) (rows downwards), or null (camera_ray_scalar). */
export function cameraRay(projection, x, y, width, height, focal) {
  if (projection === "equirect") {
    const lon = (2 * Math.PI * x) / width - Math.PI;
    const lat = 0.5 * Math.PI - (Math.PI * y) / height;
    return [Math.cos(lat) * Math.sin(lon), Math.sin(lat), Math.cos(lat) * Math.cos(lon)];
  }
  const cx = x - 0.5 * width, cy = 0.5 * height - y;
  if (projection === "perspective") {
    const inv = 1 / Math.hypot(cx, cy, focal);
    return [cx * inv, cy * inv, focal * inv];
  }
  const r = Math.hypot(cx, cy);
  const alpha = r / focal;
  if (alpha > Math.PI) return null;
  if (r === 0) return [0, 0, 1];
  const s = Math.sin(alpha) / r;
  return [cx * s, cy * s, Math.cos(alpha)];
}

export function rotate(m, v) {
  return [0, 1, 2].map((i) => m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2]);
}

/** Apparent (object-frame) horizontal field of view in degrees: the angle the object-frame directions
 * of the image's middle row sweep, left edge to right edge (can exceed 180° ahead at high β). */
export function apparentFov(state, width = 1000, height = 1000) {
  if (state.projection === "equirect") return 360;
  const rot = orientationMatrix(rad(state.look[0]), rad(state.look[1]), rad(state.look[2]));
  const motion = motionOf(state);
  const f = focalLength(state.projection, width, rad(state.fov));
  const steps = 256;
  let total = 0;
  let prev = null;
  for (let k = 0; k <= steps; k++) {
    const ray = cameraRay(state.projection, (k / steps) * width, 0.5 * height, width, height, f);
    if (!ray) { prev = null; continue; }
    const d = restDirection(rotate(rot, ray), motion);
    if (prev) {
      const dot = Math.min(Math.max(prev[0] * d[0] + prev[1] * d[1] + prev[2] * d[2], -1), 1);
      total += Math.acos(dot);
    }
    prev = d;
  }
  return (total * 180) / Math.PI;
}
