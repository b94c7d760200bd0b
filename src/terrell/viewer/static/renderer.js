// WebGL2 renderer: terrell's render loop as one fragment shader (shaders/render.frag.glsl), fed
// terrell's own mip pyramid (half float) and the CPU renderer's colour tables (float textures).
// With a sky (stars, the CMB) it composites as render/renderer.py _SkyComposite does, in linear light
// and absolute units: the panorama and the CMB into a float target, the stars added to it as point
// sprites (shaders/stars.*.glsl), then the exposure's tone map and encoding in a last pass.

import { OPTIONS } from "./options.js";
import {
  RADIANCE_POWER, TONEMAP_CODES, SAMPLING_CODES, COLOUR_CODES, SKY, shiftsColour,
  skyOn, skyToWorld, motionOf, gammaOf, dopplerRange, apexSampling, viewOf, scaledView,
} from "./state.js";
import { TileSet } from "./tiles.js";

/** Relative rounding of a table's Doppler range, known through its float32 parameters (ln D of the
 * first node and 1/step: about 1e-7 each, times ln D up to 7). */
const TABLE_RANGE_SLACK = 1e-5;
/** Texels per row of the table textures (the shader's TABLE_WIDTH; WebGL2 guarantees 2048). */
const TABLE_WIDTH = 2048;
/** Automatic exposure by terrell's rule (terrell.options): the log-average luminance of a preview
 * (long side `preview` px) to the key. */
const AUTO_EXPOSURE = OPTIONS.auto_exposure;
/** Rec.709 luminance weights of linear sRGB (terrell.constants.REC709_LUMA). */
const [LUMA_R, LUMA_G, LUMA_B] = OPTIONS.rec709_luma;
/** Table textures, in the shader's texture units from 1 on (unit 0: the panorama). */
const TABLE_TEXTURES = ["locus_psi", "bin_start", "segment_inverse", "cmf_nodes", "cmf_rgb", "cumulative", "matrices", "chroma"];
/** Texture units of the Planck table and of the sky's linear composite (read by the last pass). */
const PLANCK_UNIT = TABLE_TEXTURES.length + 1;
const ACCUM_UNIT = PLANCK_UNIT + 1;
/** Texture units of a tiled panorama's atlas and page table (tiles.js). */
const ATLAS_UNIT = ACCUM_UNIT + 1;
const PAGE_UNIT = ATLAS_UNIT + 1;
/** Pixels of a sky target round the image: a star's splat reaches STAR_PSF_RADIUS_PX past its centre
 * and its sprite one more, so a star just outside the image still lands its share inside. */
const SKY_PAD = SKY.psf_radius_px + 1;
/** The magnitude limit of "all stars". */
const NO_MAGNITUDE_LIMIT = 1e30;

/** A GLSL float literal (always with a point: 360 → "360.0"). */
const glslFloat = (x) => (Number.isInteger(x) ? x.toFixed(1) : String(x));
/** A GLSL vec3 of three numbers. */
const glslVec3 = (v) => `vec3(${v.map(glslFloat).join(", ")})`;
/** A family's codes as GLSL ints named PREFIX_NAME (the name upper-cased, "-" → "_"):
 * codeConstants("TONEMAP", {clip: 0, …}) → ["const int TONEMAP_CLIP = 0;", …]. */
const codeConstants = (prefix, codes) =>
  Object.entries(codes).map(([name, code]) => `const int ${prefix}_${name.toUpperCase().replace(/[^A-Z0-9]/g, "_")} = ${code};`);

/** The line of a shader that renderer.js replaces with terrell's constants. */
const CONSTANTS_MARKER = "// TERRELL_CONSTANTS\n";
/** A line `// TERRELL_INCLUDE name.glsl` is replaced by that file of the shader folder. */
const INCLUDE_LINE = /^\/\/ TERRELL_INCLUDE (\S+)$/m;

/** A shader with terrell's constants declared at its marker (the shaders read LUMA, the CMF range,
 * the sky's constants, the tone curves' and the codes of the filters, tone mappers, colour stages and
 * projections by name; their values are terrell's, sent in options.js) and its includes pasted in. */
function withConstants(source, includes) {
  if (!source.includes(CONSTANTS_MARKER)) throw new Error("shader: the TERRELL_CONSTANTS line is missing");
  const [first, last] = OPTIONS.cmf_range_nm;
  const { srgb, aces } = OPTIONS.curves;
  const header = [
    `const vec3 LUMA = vec3(${OPTIONS.rec709_luma.map(glslFloat).join(", ")});`,
    `const float FIRST_NM = ${glslFloat(first)};`,
    `const float LAST_NM = ${glslFloat(last)};`,
    `const float STAR_PSF_SIGMA_PX = ${glslFloat(SKY.psf_sigma_px)};`,
    `const int STAR_PSF_RADIUS_PX = ${SKY.psf_radius_px};`,
    `const float V_EFFECTIVE_NM = ${glslFloat(SKY.v_effective_nm)};`,
    `const float LOG_V_ZERO_POINT = ${glslFloat(SKY.log_v_zero_point)};`,
    `const float RADIATION_C2_NM_K = ${glslFloat(SKY.radiation_c2_nm_k)};`,
    `const float LOG_RADIATION_C1 = ${glslFloat(SKY.log_radiation_c1)};`,
    `const float APEX_SAMPLES_PER_SCALE = ${glslFloat(SKY.apex.samples_per_scale)};`,
    `const int MAX_APEX_SUPERSAMPLE = ${SKY.apex.max_supersample};`,
    `const int TILE_BORDER = ${OPTIONS.tiles.border};`,
    `const int TILE_MAX_LEVELS = ${OPTIONS.tiles.max_levels};`,
    // The sRGB curve (terrell.colour.transfer): e = SRGB_SLOPE·v up to SRGB_LINEAR_KNEE, else
    // SRGB_SCALE·v^(1/SRGB_EXPONENT) − SRGB_OFFSET.
    `const float SRGB_LINEAR_KNEE = ${glslFloat(srgb.linear_knee)};`,
    `const float SRGB_SLOPE = ${glslFloat(srgb.slope)};`,
    `const float SRGB_SCALE = ${glslFloat(srgb.scale)};`,
    `const float SRGB_OFFSET = ${glslFloat(srgb.offset)};`,
    `const float SRGB_EXPONENT = ${glslFloat(srgb.exponent)};`,
    // The ACES fit (terrell.render.loop ACES_INPUT, ACES_OUTPUT: rows; ACES_CURVE: a … e).
    `const vec3 ACES_INPUT[3] = vec3[3](${aces.input.map(glslVec3).join(", ")});`,
    `const vec3 ACES_OUTPUT[3] = vec3[3](${aces.output.map(glslVec3).join(", ")});`,
    `const float ACES_CURVE[5] = float[5](${aces.curve.map(glslFloat).join(", ")});`,
    // The codes (terrell.options): SAMPLING_BILINEAR, …, SAMPLING_GPU (viewer_sampling's); TONEMAP_CLIP,
    // TONEMAP_REINHARD, TONEMAP_ACES; COLOUR_NONE, COLOUR_DOMINANT_WAVELENGTH, …; PROJECTION_PERSPECTIVE,
    // PROJECTION_EQUIRECT, PROJECTION_FISHEYE_EQUIDISTANT, PROJECTION_FISHEYE_EQUISOLID.
    ...codeConstants("SAMPLING", SAMPLING_CODES),
    ...codeConstants("TONEMAP", TONEMAP_CODES),
    ...codeConstants("COLOUR", COLOUR_CODES),
    ...codeConstants("PROJECTION", OPTIONS.codes.projection),
  ].join("\n");
  let out = source.replace(CONSTANTS_MARKER, header + "\n");
  for (let match = out.match(INCLUDE_LINE); match; match = out.match(INCLUDE_LINE)) {
    if (!(match[1] in includes)) throw new Error(`shader: no include ${match[1]}`);
    out = out.replace(match[0], () => includes[match[1]]); // a function: no "$" patterns in the text
  }
  return out;
}

async function fetchText(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: ${r.status} ${(await r.text()).trim()}`);
  return r.text();
}

export class Renderer {
  constructor(canvas) {
    this.canvas = canvas;
    const gl = canvas.getContext("webgl2", { preserveDrawingBuffer: true, antialias: false, alpha: false, depth: false, stencil: false });
    if (!gl) throw new Error("this browser has no WebGL2");
    this.gl = gl;
    this.maxTextureSize = gl.getParameter(gl.MAX_TEXTURE_SIZE);
    this.aniso = gl.getExtension("EXT_texture_filter_anisotropic");
    this.colorBufferFloat = gl.getExtension("EXT_color_buffer_float");
    this.floatBlend = gl.getExtension("EXT_float_blend");
    this.timer = gl.getExtension("EXT_disjoint_timer_query_webgl2");
    this.panorama = null; // {meta, texture, width, height, topLevel}
    this.tables = null; // {spectrum, code, range: [Dmin, Dmax] covered (matrix/chroma), ...}
    this.lastFrameMs = NaN;
    this.lastExposureEv = 0;
  }

  async init(base = new URL("shaders/", import.meta.url).href) {
    const names = [
      "fullscreen.vert.glsl", "render.frag.glsl", "stars.vert.glsl", "stars.frag.glsl", "common.glsl", "blackbody.glsl",
      "hud.vert.glsl", "hud.frag.glsl",
    ];
    const texts = Object.fromEntries(await Promise.all(names.map(async (name) => [name, await fetchText(new URL(name, base).href)])));
    /** The shaders' sources, for the programs made later (the VR HUD's, xr.js). */
    this.shaderTexts = texts;
    const gl = this.gl;
    const main = this._program(texts["fullscreen.vert.glsl"], withConstants(texts["render.frag.glsl"], texts));
    this.program = main.program;
    this.uniforms = main.uniforms;
    const stars = this._program(withConstants(texts["stars.vert.glsl"], texts), withConstants(texts["stars.frag.glsl"], texts));
    this.starProgram = stars.program;
    this.starUniforms = stars.uniforms;
    this.vao = gl.createVertexArray();
    gl.useProgram(this.program);
    gl.uniform1i(this.uniforms.panorama, 0);
    TABLE_TEXTURES.forEach((name, k) => this.uniforms[name] && gl.uniform1i(this.uniforms[name], k + 1));
    gl.uniform1i(this.uniforms.planck, PLANCK_UNIT);
    gl.uniform1i(this.uniforms.accum, ACCUM_UNIT);
    gl.uniform1i(this.uniforms.atlas, ATLAS_UNIT);
    gl.uniform1i(this.uniforms.page_table, PAGE_UNIT);
    gl.useProgram(this.starProgram);
    gl.uniform1i(this.starUniforms.planck, PLANCK_UNIT);
    // Placeholder tables so that every sampler is complete before the first fetch.
    this.emptyTables = this._uploadTables({ code: COLOUR_CODES.none, spectrum: null, arrays: {} });
    this.tables = this.emptyTables;
    gl.activeTexture(gl.TEXTURE0 + PLANCK_UNIT);
    this.emptyPlanck = this._tableTexture(new Float32Array(6), 3, false);
    gl.activeTexture(gl.TEXTURE0 + ACCUM_UNIT);
    this.emptyAccum = this._tableTexture(new Float32Array(3), 3, false);
    // An ordinary panorama's stand-ins for the tiled one's atlas and page table (every sampler complete).
    gl.activeTexture(gl.TEXTURE0 + ATLAS_UNIT);
    this.emptyAtlas = this._tableTexture(new Float32Array(3), 3, false);
    gl.activeTexture(gl.TEXTURE0 + PAGE_UNIT);
    this.emptyPage = this._tableTexture(new Int32Array([-1]), 1, true);
    /** A tiled panorama's tiles (tiles.js), or null; `onTiles` is called when one arrives. */
    this.tileSet = null;
    this.onTiles = () => {};
    this.sky = null; // {count, vao, planck: texture, grid, toRgb}
    this.skyTargets = {}; // "display" and "preview": {width, height, texture, fbo, pixels}
  }

  /** A linked program of two shader sources, and its uniforms' locations by name. */
  _program(vertexSource, fragmentSource) {
    const gl = this.gl;
    const program = gl.createProgram();
    for (const [type, source] of [[gl.VERTEX_SHADER, vertexSource], [gl.FRAGMENT_SHADER, fragmentSource]]) {
      const shader = gl.createShader(type);
      gl.shaderSource(shader, source);
      gl.compileShader(shader);
      if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(shader));
      gl.attachShader(program, shader);
    }
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error("program: " + gl.getProgramInfoLog(program));
    const uniforms = {};
    const count = gl.getProgramParameter(program, gl.ACTIVE_UNIFORMS);
    for (let i = 0; i < count; i++) {
      const info = gl.getActiveUniform(program, i);
      const name = info.name.replace(/\[0\]$/, "");
      uniforms[name] = gl.getUniformLocation(program, info.name);
    }
    return { program, uniforms };
  }

  // --- sky ---------------------------------------------------------------------------------------

  /** Whether the sky (stars and the Planck table) is loaded; true if the state needs none. */
  skyServes(state) {
    return !skyOn(state) || this.sky !== null;
  }

  /** Whether this browser can draw the sky (float targets, big enough point sprites); throws why not. */
  checkSky() {
    const gl = this.gl;
    if (!this.colorBufferFloat) throw new Error("the sky needs float render targets (EXT_color_buffer_float), which this browser lacks");
    const sprite = 2 * SKY.psf_radius_px + 3;
    if (gl.getParameter(gl.ALIASED_POINT_SIZE_RANGE)[1] < sprite) throw new Error(`the stars need ${sprite}-pixel point sprites, which this browser lacks`);
  }

  /** Upload the stars (ICRS directions, temperatures, ln Ω) and the Planck table (site.js skyData). */
  setSky({ meta, arrays }) {
    const gl = this.gl;
    this.checkSky();
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    for (const [name, size] of [["direction", 3], ["temperature", 1], ["log_solid_angle", 1]]) {
      const location = gl.getAttribLocation(this.starProgram, name);
      const vbo = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
      gl.bufferData(gl.ARRAY_BUFFER, arrays[name], gl.STATIC_DRAW);
      gl.enableVertexAttribArray(location);
      gl.vertexAttribPointer(location, size, gl.FLOAT, false, 0, 0);
    }
    gl.bindVertexArray(null);
    gl.activeTexture(gl.TEXTURE0 + PLANCK_UNIT);
    const planck = this._tableTexture(arrays.planck, 3, false);
    const count = meta.arrays.find((a) => a.name === "planck").shape[0];
    this.sky = { count: meta.count, vao, planck, planckCount: count, grid: meta.planck_grid, toRgb: meta.planck_to_rgb.flat() };
    return this.sky;
  }

  /** The float target `key` of w × h image pixels (and SKY_PAD round them), made or resized. */
  _skyTarget(key, w, h) {
    const gl = this.gl;
    let target = this.skyTargets[key];
    if (target && target.width === w && target.height === h) return target;
    if (target) {
      gl.deleteFramebuffer(target.fbo);
      gl.deleteTexture(target.texture);
    }
    // Float32 where it can be blended (EXT_float_blend), else half floats: the exposure is applied
    // before the sum, so the composite's values are the image's, of order 1.
    const format = this.floatBlend ? gl.RGBA32F : gl.RGBA16F;
    const texture = gl.createTexture();
    gl.activeTexture(gl.TEXTURE0 + ACCUM_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.texStorage2D(gl.TEXTURE_2D, 1, format, w + 2 * SKY_PAD, h + 2 * SKY_PAD);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    const fbo = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, texture, 0);
    const status = gl.checkFramebufferStatus(gl.FRAMEBUFFER);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.bindTexture(gl.TEXTURE_2D, this.emptyAccum);
    if (status !== gl.FRAMEBUFFER_COMPLETE) throw new Error(`the sky's float target is incomplete (0x${status.toString(16)})`);
    target = { width: w, height: h, texture, fbo, pixels: null };
    this.skyTargets[key] = target;
    return target;
  }

  /** The composite of `state` seen through `view` (state.js viewOf) into `target` (linear): the
   * panorama × panorama_radiance and the CMB (one pass), then the stars added; every radiance in
   * W·m⁻²·sr⁻¹·nm⁻¹ times `scale`. */
  _composite(state, target, scale, view) {
    const gl = this.gl;
    const w = target.width, h = target.height;
    gl.bindFramebuffer(gl.FRAMEBUFFER, target.fbo);
    gl.viewport(0, 0, w + 2 * SKY_PAD, h + 2 * SKY_PAD);
    gl.clearColor(0, 0, 0, 0);
    gl.clear(gl.COLOR_BUFFER_BIT);
    gl.viewport(SKY_PAD, SKY_PAD, w, h);
    gl.useProgram(this.program);
    this._setUniforms(state, {
      width: w, height: h, encode: false, exposureScale: scale * state.panorama_radiance, origin: [SKY_PAD, SKY_PAD],
      cmbLogScale: state.cmb ? Math.log(scale) : null,
    }, view);
    this._draw();
    if (state.stars !== null) {
      gl.viewport(0, 0, w + 2 * SKY_PAD, h + 2 * SKY_PAD);
      gl.useProgram(this.starProgram);
      this._setStarUniforms(state, w, h, scale, view);
      gl.enable(gl.BLEND);
      gl.blendEquation(gl.FUNC_ADD);
      gl.blendFunc(gl.ONE, gl.ONE);
      gl.bindVertexArray(this.sky.vao);
      // Equirect: each star and its copies over the seam and the poles (stars.vert.glsl).
      gl.drawArraysInstanced(gl.POINTS, 0, this.sky.count, state.projection === "equirect" ? 4 : 1);
      gl.disable(gl.BLEND);
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
  }

  _setStarUniforms(state, w, h, scale, view) {
    const gl = this.gl;
    const u = this.starUniforms;
    const rot = view.rotation;
    const motion = motionOf(state);
    const columns = (m) => new Float32Array([0, 1, 2].flatMap((c) => [m[0][c], m[1][c], m[2][c]]));
    const power = RADIANCE_POWER[state.effects];
    gl.uniformMatrix3fv(u.sky_to_world, false, columns(skyToWorld(state)));
    gl.uniformMatrix3fv(u.rot, false, columns(rot));
    gl.uniform3f(u.heading, ...motion.heading);
    gl.uniform1f(u.speed, motion.speed);
    gl.uniform1f(u.one_minus_speed, motion.oneMinusSpeed);
    gl.uniform1f(u.gamma, motion.gamma);
    gl.uniform1i(u.projection_code, view.projectionCode);
    gl.uniform2f(u.size, w, h);
    gl.uniform1f(u.pad, SKY_PAD);
    gl.uniform4f(u.camera, ...view.camera);
    gl.uniform1f(u.log_exposure, Math.log(scale));
    // A point source's flux goes as D^(power + 2) where a pixel's radiance goes as D^power (dΩ′ = D² dΩ).
    gl.uniform1f(u.flux_power, power ? power + 2 : 0);
    gl.uniform1i(u.shift, shiftsColour(state) ? 1 : 0);
    gl.uniform1i(u.keep_luminance, state.effects === "doppler" ? 1 : 0);
    gl.uniform1f(u.magnitude_limit, state.stars === "all" ? NO_MAGNITUDE_LIMIT : state.stars);
    this._setPlanckUniforms(u);
  }

  _setPlanckUniforms(u) {
    const gl = this.gl;
    const sky = this.sky;
    gl.activeTexture(gl.TEXTURE0 + PLANCK_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, sky ? sky.planck : this.emptyPlanck);
    gl.uniform1i(u.planck_count, sky ? sky.planckCount : 1);
    gl.uniform3f(u.planck_grid, ...(sky ? sky.grid : [0, 1, 1]));
    const m = sky ? sky.toRgb : [0, 0, 0, 0, 0, 0, 0, 0, 0];
    gl.uniformMatrix3fv(u.planck_to_rgb, false, new Float32Array([m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]]));
  }

  // --- panorama ----------------------------------------------------------------------------------

  /** Upload a panorama's levels (site.js panorama: `meta` and `levels`, each {width, height, format,
   * data}); a tiled one's (`tiles`: its site.json entry) are its base, and its tiles stream from `site`. */
  setPanorama({ meta, levels, tiles = null }, site = null) {
    const gl = this.gl;
    const texture = gl.createTexture();
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    // GL mip levels must halve (floor) each step; terrell's halve the height and keep W = 2H, which
    // agrees for every level of a power-of-two height. Upload the levels that agree.
    let uploaded = 0;
    let w = levels[0].width, h = levels[0].height;
    for (const [k, level] of levels.entries()) {
      if (k > 0) {
        w = Math.max(1, w >> 1);
        h = Math.max(1, h >> 1);
        if (level.width !== w || level.height !== h) break;
      }
      if (level.format === "srgb8") {
        // 8-bit sRGB codes: the GPU decodes them to linear before filtering, as terrell's samplers do.
        gl.texImage2D(gl.TEXTURE_2D, k, gl.SRGB8, level.width, level.height, 0, gl.RGB, gl.UNSIGNED_BYTE, level.data);
      } else {
        gl.texImage2D(gl.TEXTURE_2D, k, gl.RGB16F, level.width, level.height, 0, gl.RGB, gl.HALF_FLOAT, level.data);
      }
      uploaded = k + 1;
    }
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_BASE_LEVEL, 0);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAX_LEVEL, uploaded - 1);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.REPEAT);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    if (this.aniso) {
      const max = gl.getParameter(this.aniso.MAX_TEXTURE_MAX_ANISOTROPY_EXT);
      gl.texParameterf(gl.TEXTURE_2D, this.aniso.TEXTURE_MAX_ANISOTROPY_EXT, Math.min(16, max));
    }
    if (this.panorama) gl.deleteTexture(this.panorama.texture);
    if (this.tileSet) this.tileSet.dispose();
    this.tileSet = null;
    if (tiles) {
      // The base is level tiles.tiles.levels.length of the whole chain; level0_size is the panorama's.
      gl.activeTexture(gl.TEXTURE0 + ATLAS_UNIT);
      this.tileSet = new TileSet(gl, tiles, site, () => this.onTiles());
      const base = tiles.tiles.levels.length;
      this.panorama = { meta, texture, width: tiles.width, height: tiles.height, topLevel: base + uploaded - 1 };
      return;
    }
    this.panorama = { meta, texture, width: levels[0].width, height: levels[0].height, topLevel: uploaded - 1 };
  }

  // --- colour tables -----------------------------------------------------------------------------

  /** True if the loaded tables serve `state` (spectrum and the Doppler range of its speed). */
  tablesServe(state) {
    if (!shiftsColour(state)) return true;
    const t = this.tables;
    if (!t || t.spectrum !== state.spectrum) return false;
    if (t.code === COLOUR_CODES["dominant-wavelength"]) return true; // its tables do not depend on D
    // Beyond the tables' whole extent (D past 1024: the slider's top speeds) the CPU freezes the
    // colour at the end value too, so only the part of the range within the extent must be covered.
    let [lo, hi] = dopplerRange(state.beta);
    lo = Math.max(lo, t.extent[0]);
    hi = Math.min(hi, t.extent[1]);
    // The range is known through float32 table parameters: a relative slack of their rounding.
    return lo >= t.range[0] * (1 - TABLE_RANGE_SLACK) && hi <= t.range[1] * (1 + TABLE_RANGE_SLACK);
  }

  /** Upload the colour tables of a spectrum (site.js tables) in place of the current ones. */
  setTables(tables) {
    const uploaded = this._uploadTables(tables);
    if (this.tables && this.tables !== this.emptyTables) this._deleteTables(this.tables);
    this.tables = uploaded;
    return uploaded;
  }

  _uploadTables(meta) {
    const gl = this.gl;
    const arrays = meta.arrays;
    const get = (name, shape, fill = 0) => arrays[name] || { shape, data: new Float32Array(shape.reduce((x, y) => x * y, 1)).fill(fill) };
    const t = { spectrum: meta.spectrum, code: meta.code, arrays, textures: {} };
    const layout = {
      locus_psi: [get("locus_psi", [2]), 1],
      bin_start: [arrays.bin_start || { shape: [2], data: new Int32Array(2) }, 1],
      segment_inverse: [get("segment_inverse", [1, 3, 3]), 3],
      cmf_nodes: [get("cmf_nodes", [471, 3]), 3],
      cmf_rgb: [get("cmf_rgb", [471, 3]), 3],
      cumulative: [get("cumulative", [471, 3]), 3],
      matrices: [get("matrices", [2, 3, 3]), 3],
      chroma: [get("chroma", [2, 3, 2, 2, 3]), 3],
    };
    TABLE_TEXTURES.forEach((name, k) => {
      const [array, channels] = layout[name];
      gl.activeTexture(gl.TEXTURE1 + k);
      t.textures[name] = this._tableTexture(array.data, channels, name === "bin_start");
    });
    t.small = {
      to_xyz: get("to_xyz", [3, 3]).data,
      to_rgb: get("to_rgb", [3, 3]).data,
      purple_inverse: get("purple_inverse", [3, 3]).data,
      block_inverse: get("block_inverse", [3, 3]).data,
      params: get("params", [15]).data,
      table_params: arrays.table_params ? arrays.table_params.data : new Float32Array([0, 1]),
    };
    t.counts = {
      locus_count: layout.locus_psi[0].shape[0],
      bin_count: layout.bin_start[0].shape[0],
      matrix_count: layout.matrices[0].shape[0],
      // The chroma table is node-major, (n_D, 3, R, R, 3): the site's files hold a few ln D nodes each.
      chroma_res: layout.chroma[0].shape[2],
      chroma_count: layout.chroma[0].shape[0],
    };
    // The Doppler range the ln D tables cover (the shader clamps beyond it: refetch before that), and
    // the extent of the model's whole grid.
    t.extent = meta.extent || [0, Infinity];
    const [start, inv] = t.small.table_params;
    const nodes = t.code === COLOUR_CODES["chroma-table"] ? t.counts.chroma_count : t.counts.matrix_count;
    t.range = [Math.exp(start), Math.exp(start + (nodes - 1) / inv)];
    return t;
  }

  _tableTexture(data, channels, integer) {
    const gl = this.gl;
    const texels = Math.max(1, Math.ceil(data.length / channels));
    const width = Math.min(TABLE_WIDTH, texels);
    const height = Math.ceil(texels / width);
    const padded = new data.constructor(width * height * channels);
    padded.set(data);
    const texture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    if (integer) gl.texImage2D(gl.TEXTURE_2D, 0, gl.R32I, width, height, 0, gl.RED_INTEGER, gl.INT, padded);
    else if (channels === 1) gl.texImage2D(gl.TEXTURE_2D, 0, gl.R32F, width, height, 0, gl.RED, gl.FLOAT, padded);
    else gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGB32F, width, height, 0, gl.RGB, gl.FLOAT, padded);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    return texture;
  }

  _deleteTables(t) {
    for (const tex of Object.values(t.textures)) this.gl.deleteTexture(tex);
  }

  // --- drawing -----------------------------------------------------------------------------------

  /** Set every uniform of `state` seen through `view` (state.js viewOf: its camera-to-world rotation,
   * intrinsics and projection); `target` = {width, height, encode, exposureScale, origin (the image's
   * first pixel in the render target; in the last pass of a sky, the offset from the target's pixels
   * to the composite's)} and, for a sky's passes, cmbLogScale (ln of the scale of absolute radiance;
   * null: no CMB) and accum (the composite the last pass reads). */
  _setUniforms(state, target, view) {
    const gl = this.gl;
    const u = this.uniforms;
    const p = this.panorama;
    const t = shiftsColour(state) ? this.tables : this.emptyTables;
    const shifts = t.code !== COLOUR_CODES.none && shiftsColour(state);
    const rot = view.rotation;
    const motion = motionOf(state);
    gl.uniform2f(u.size, target.width, target.height);
    gl.uniform1i(u.projection_code, view.projectionCode);
    gl.uniform4f(u.camera, ...view.camera);
    // GLSL mat3 is column-major: pass the transpose of the row-major matrix's rows.
    gl.uniformMatrix3fv(u.rot, false, new Float32Array([0, 1, 2].flatMap((c) => [rot[0][c], rot[1][c], rot[2][c]])));
    gl.uniform3f(u.heading, ...motion.heading);
    gl.uniform1f(u.speed, motion.speed);
    gl.uniform1f(u.one_minus_speed, motion.oneMinusSpeed);
    gl.uniform1f(u.gamma, motion.gamma);
    gl.uniform1f(u.radiance_power, RADIANCE_POWER[state.effects]);
    gl.uniform1i(u.colour_code, shifts ? t.code : COLOUR_CODES.none);
    gl.uniform1i(u.keep_luminance, state.effects === "doppler" ? 1 : 0);
    gl.uniform1i(u.gamut, shifts ? 1 : 0);
    gl.uniform1f(u.exposure_scale, target.exposureScale);
    gl.uniform1i(u.tonemap_code, TONEMAP_CODES[state.tonemap]);
    gl.uniform1i(u.encode, target.encode ? 1 : 0);
    gl.uniform1i(u.sampling_code, SAMPLING_CODES[state.sampling]);
    gl.uniform1i(u.max_aniso, OPTIONS.defaults.max_aniso);
    gl.uniform2f(u.level0_size, p.width, p.height);
    gl.uniform1f(u.top_level, p.topLevel);
    gl.uniform1i(u.tiled, this.tileSet ? 1 : 0);
    if (this.tileSet) this.tileSet.setUniforms(u);
    gl.activeTexture(gl.TEXTURE0 + ATLAS_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, this.tileSet ? this.tileSet.atlas : this.emptyAtlas);
    gl.activeTexture(gl.TEXTURE0 + PAGE_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, this.tileSet ? this.tileSet.pageTexture : this.emptyPage);
    const m3 = (a) => new Float32Array([a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]]);
    gl.uniformMatrix3fv(u.to_xyz, false, m3(t.small.to_xyz));
    gl.uniformMatrix3fv(u.to_rgb, false, m3(t.small.to_rgb));
    gl.uniformMatrix3fv(u.purple_inverse, false, m3(t.small.purple_inverse));
    gl.uniformMatrix3fv(u.block_inverse, false, m3(t.small.block_inverse));
    gl.uniform1fv(u.params, t.small.params);
    gl.uniform2f(u.table_params, t.small.table_params[0], t.small.table_params[1]);
    for (const [name, value] of Object.entries(t.counts)) gl.uniform1i(u[name], value);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, p.texture);
    TABLE_TEXTURES.forEach((name, k) => {
      gl.activeTexture(gl.TEXTURE1 + k);
      gl.bindTexture(gl.TEXTURE_2D, t.textures[name]);
    });
    // The sky's: the CMB (shifted as the effects shift colour) and the last pass's composite.
    const origin = target.origin || [0, 0];
    gl.uniform2f(u.origin, origin[0], origin[1]);
    const cmb = target.cmbLogScale !== undefined && target.cmbLogScale !== null;
    gl.uniform1i(u.cmb, cmb ? 1 : 0);
    gl.uniform1f(u.cmb_temperature, SKY.cmb_temperature_k);
    gl.uniform1f(u.cmb_log_scale, cmb ? target.cmbLogScale : 0);
    const [apexScale, apexReach] = cmb ? apexSampling(state) : [0, 0];
    gl.uniform1f(u.cmb_apex_scale, apexScale);
    gl.uniform1f(u.cmb_apex_reach, apexReach);
    gl.uniform1i(u.shift, shiftsColour(state) ? 1 : 0);
    gl.uniform1i(u.present, target.accum ? 1 : 0);
    this._setPlanckUniforms(u);
    gl.activeTexture(gl.TEXTURE0 + ACCUM_UNIT);
    gl.bindTexture(gl.TEXTURE_2D, target.accum || this.emptyAccum);
  }

  _draw() {
    const gl = this.gl;
    gl.bindVertexArray(this.vao);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }

  /** Exposure (EV) of a view by terrell's rule: the log-average luminance of a small preview to the
   * key. `view` (state.js viewOf) is the view's at its own size, scaled here to the preview's. */
  autoExposureEv(state, aspect, view = null) {
    const gl = this.gl;
    let w, h;
    const preview = AUTO_EXPOSURE.preview;
    if (aspect >= 1) { w = preview; h = Math.max(1, Math.round(preview / aspect)); }
    else { w = Math.max(1, Math.round(preview * aspect)); h = preview; }
    const seen = view ? scaledView(view, w, h) : viewOf(state, w, h);
    if (!this.previewTarget || this.previewTarget.width !== w || this.previewTarget.height !== h) {
      if (this.previewTarget) {
        gl.deleteFramebuffer(this.previewTarget.fbo);
        gl.deleteTexture(this.previewTarget.texture);
      }
      const texture = gl.createTexture();
      gl.activeTexture(gl.TEXTURE0);
      gl.bindTexture(gl.TEXTURE_2D, texture);
      gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA32F, w, h);
      const fbo = gl.createFramebuffer();
      gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, texture, 0);
      this.previewTarget = { width: w, height: h, texture, fbo, pixels: new Float32Array(w * h * 4) };
    }
    let target = this.previewTarget;
    // With a sky: its composite, measured in units of the panorama's radiance (absolute radiances,
    // ~1e-8, would be swamped by the log-average's δ), the EV turned back into absolute units after.
    const sky = skyOn(state);
    if (sky) {
      target = this._skyTarget("preview", w, h);
      this._composite(state, target, 1 / state.panorama_radiance, seen);
      if (!target.pixels) target.pixels = new Float32Array(w * h * 4);
      gl.bindFramebuffer(gl.FRAMEBUFFER, target.fbo);
      gl.readPixels(SKY_PAD, SKY_PAD, w, h, gl.RGBA, gl.FLOAT, target.pixels);
    } else {
      gl.bindFramebuffer(gl.FRAMEBUFFER, target.fbo);
      gl.viewport(0, 0, w, h);
      gl.useProgram(this.program);
      this._setUniforms(state, { width: w, height: h, encode: false, exposureScale: 1 }, seen);
      this._draw();
      gl.readPixels(0, 0, w, h, gl.RGBA, gl.FLOAT, target.pixels);
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    const px = target.pixels;
    let sum = 0, count = 0, positive = false;
    for (let i = 0; i < px.length; i += 4) {
      if (px[i + 3] === 0) continue; // outside the fisheye circle: sees nothing
      const y = LUMA_R * px[i] + LUMA_G * px[i + 1] + LUMA_B * px[i + 2];
      if (y > 0) positive = true;
      sum += Math.log(AUTO_EXPOSURE.log_average_delta + y);
      count++;
    }
    if (count === 0 || !positive) return 0;
    return Math.log2(AUTO_EXPOSURE.key / Math.exp(sum / count)) - (sky ? Math.log2(state.panorama_radiance) : 0);
  }

  /**
   * Render `state` into `framebuffer` (null: the canvas) through each of `views` (state.js viewOf,
   * each with its `viewport` [x, y, width, height] in the framebuffer and, with a sky, a `key` naming
   * its float target); by default one view of the whole canvas. `exposureEv` overrides the state's
   * exposure (a headset measures "auto" a few times a second, not every frame). With `sync`, waits
   * for the GPU so that lastFrameMs is the frame's real time. Returns the exposure used (EV).
   */
  render(state, { views = null, framebuffer = null, exposureEv = null, sync = true } = {}) {
    const gl = this.gl;
    if (!this.panorama) return 0;
    const width = this.canvas.width, height = this.canvas.height;
    views = views || [{ ...viewOf(state, width, height), viewport: [0, 0, width, height], key: "display" }];
    const t0 = performance.now();
    let ev = exposureEv;
    if (ev === null) {
      const [, , w, h] = views[0].viewport;
      ev = state.exposure === "auto" ? this.autoExposureEv(state, w / h, views[0]) : state.exposure;
    }
    // A tiled panorama: the tiles each region of each view needs, asked for (they arrive later, and
    // are drawn from their ancestors until then).
    if (this.tileSet) this.tileSet.update(views, motionOf(state));
    const t1 = performance.now();
    for (const view of views) {
      const [x, y, w, h] = view.viewport;
      if (skyOn(state)) {
        // The sky's composite in linear light, then its tone map and encoding.
        const target = this._skyTarget(view.key, w, h);
        this._composite(state, target, 2 ** ev, view);
        gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
        gl.viewport(x, y, w, h);
        gl.useProgram(this.program);
        this._setUniforms(state, { width: w, height: h, encode: true, exposureScale: 1, origin: [SKY_PAD - x, SKY_PAD - y], accum: target.texture }, view);
      } else {
        gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
        gl.viewport(x, y, w, h);
        gl.useProgram(this.program);
        this._setUniforms(state, { width: w, height: h, encode: true, exposureScale: 2 ** ev, origin: [x, y] }, view);
      }
      this._draw();
    }
    if (sync) {
      // gl.finish alone may return before the GPU process has drawn (Chromium); reading one pixel
      // back waits for the frame, so lastFrameMs is the real draw time (plus one small round trip).
      gl.finish();
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, this.onePixel || (this.onePixel = new Uint8Array(4)));
    }
    const t2 = performance.now();
    // Any WebGL error of the frame (a feedback loop, an incomplete target), for the page to report.
    this.lastGlError = gl.getError();
    this.lastFrameMs = t2 - t1;
    this.lastAutoExposureMs = t1 - t0;
    this.lastExposureEv = ev;
    return ev;
  }

  /** The canvas's pixels, top row first, RGBA 8 bit. */
  readPixels() {
    const gl = this.gl;
    const w = this.canvas.width, h = this.canvas.height;
    const raw = new Uint8Array(w * h * 4);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, raw);
    const out = new Uint8Array(w * h * 4);
    const row = w * 4;
    for (let j = 0; j < h; j++) out.set(raw.subarray((h - 1 - j) * row, (h - j) * row), j * row);
    return { width: w, height: h, data: out };
  }
}

export { gammaOf };
