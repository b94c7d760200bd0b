// WebGL2 renderer: terrell's render loop as one fragment shader (shaders/render.frag.glsl), fed
// terrell's own mip pyramid (half float) and the CPU renderer's colour tables (float textures).

import { OPTIONS } from "./options.js";
import {
  RADIANCE_POWER, TONEMAP_CODES, SAMPLING_CODES, PROJECTION_CODES, COLOUR_CODES, MAX_BETA, shiftsColour,
  orientationMatrix, motionOf, gammaOf, focalLength, dopplerRange,
} from "./state.js";

/** Texels per row of the table textures (the shader's TABLE_WIDTH; WebGL2 guarantees 2048). */
const TABLE_WIDTH = 2048;
/** Automatic exposure by terrell's rule (terrell.options): the log-average luminance of a preview
 * (long side `preview` px) to the key. */
const AUTO_EXPOSURE = OPTIONS.auto_exposure;
/** Rec.709 luminance weights of linear sRGB (terrell.constants.REC709_LUMA). */
const [LUMA_R, LUMA_G, LUMA_B] = OPTIONS.rec709_luma;
/** Table textures, in the shader's texture units from 1 on (unit 0: the panorama). */
const TABLE_TEXTURES = ["locus_psi", "bin_start", "segment_inverse", "cmf_nodes", "cumulative", "matrices", "chroma"];

/** A GLSL float literal (always with a point: 360 → "360.0"). */
const glslFloat = (x) => (Number.isInteger(x) ? x.toFixed(1) : String(x));

/** The line of the fragment shader that renderer.js replaces with terrell's constants. */
const CONSTANTS_MARKER = "// TERRELL_CONSTANTS\n";

/** The fragment shader with terrell's constants declared at its marker (the shader reads LUMA and
 * the CMF range by name; their values are terrell.constants', sent in options.js). */
function withConstants(source) {
  if (!source.includes(CONSTANTS_MARKER)) throw new Error("shader: the TERRELL_CONSTANTS line is missing");
  const [first, last] = OPTIONS.cmf_range_nm;
  const header = [
    `const vec3 LUMA = vec3(${OPTIONS.rec709_luma.map(glslFloat).join(", ")});`,
    `const float FIRST_NM = ${glslFloat(first)};`,
    `const float LAST_NM = ${glslFloat(last)};`,
  ].join("\n");
  return source.replace(CONSTANTS_MARKER, header + "\n");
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
    this.timer = gl.getExtension("EXT_disjoint_timer_query_webgl2");
    this.panorama = null; // {meta, texture, width, height, topLevel}
    this.tables = null; // {spectrum, code, range: [Dmin, Dmax] covered (matrix/chroma), ...}
    this.lastFrameMs = NaN;
    this.lastExposureEv = 0;
  }

  async init(base = "/static/shaders/") {
    const [vs, fragment] = await Promise.all([fetchText(base + "fullscreen.vert.glsl"), fetchText(base + "render.frag.glsl")]);
    const fs = withConstants(fragment);
    const gl = this.gl;
    const program = gl.createProgram();
    for (const [type, source] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
      const shader = gl.createShader(type);
      gl.shaderSource(shader, source);
      gl.compileShader(shader);
      if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(shader));
      gl.attachShader(program, shader);
    }
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error("program: " + gl.getProgramInfoLog(program));
    this.program = program;
    this.vao = gl.createVertexArray();
    this.uniforms = {};
    const count = gl.getProgramParameter(program, gl.ACTIVE_UNIFORMS);
    for (let i = 0; i < count; i++) {
      const info = gl.getActiveUniform(program, i);
      const name = info.name.replace(/\[0\]$/, "");
      this.uniforms[name] = gl.getUniformLocation(program, info.name);
    }
    gl.useProgram(program);
    gl.uniform1i(this.uniforms.panorama, 0);
    TABLE_TEXTURES.forEach((name, k) => this.uniforms[name] && gl.uniform1i(this.uniforms[name], k + 1));
    // Placeholder tables so that every sampler is complete before the first fetch.
    this.emptyTables = this._uploadTables({ code: 0, spectrum: null, arrays: [] }, new ArrayBuffer(0));
    this.tables = this.emptyTables;
  }

  // --- panorama ----------------------------------------------------------------------------------

  /** Fetch and upload the current panorama (or the one `meta` describes), downscaled to the GPU's limit. */
  async loadPanorama(meta = null) {
    if (!meta || meta.width > this.maxTextureSize) {
      const query = `max_width=${this.maxTextureSize}` + (meta ? `&id=${meta.id}` : "");
      const r = await fetch(`/api/panorama?${query}`);
      if (!r.ok) throw new Error(`panorama: ${r.status} ${(await r.text()).trim()}`);
      meta = await r.json();
    }
    const r = await fetch(meta.url);
    if (!r.ok) throw new Error(`panorama bytes: ${r.status}`);
    const buffer = await r.arrayBuffer();
    this.setPanorama(meta, buffer);
    return meta;
  }

  setPanorama(meta, buffer) {
    const gl = this.gl;
    const texture = gl.createTexture();
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, texture);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    // GL mip levels must halve (floor) each step; terrell's halve the height and keep W = 2H, which
    // agrees for every level of a power-of-two height. Upload the levels that agree.
    let uploaded = 0;
    let w = meta.levels[0].width, h = meta.levels[0].height;
    for (const [k, level] of meta.levels.entries()) {
      if (k > 0) {
        w = Math.max(1, w >> 1);
        h = Math.max(1, h >> 1);
        if (level.width !== w || level.height !== h) break;
      }
      if (meta.format === "srgb8") {
        // 8-bit sRGB codes: the GPU decodes them to linear before filtering, as terrell's samplers do.
        const data = new Uint8Array(buffer, level.offset, level.length);
        gl.texImage2D(gl.TEXTURE_2D, k, gl.SRGB8, level.width, level.height, 0, gl.RGB, gl.UNSIGNED_BYTE, data);
      } else {
        const data = new Uint16Array(buffer.slice(level.offset, level.offset + level.length));
        gl.texImage2D(gl.TEXTURE_2D, k, gl.RGB16F, level.width, level.height, 0, gl.RGB, gl.HALF_FLOAT, data);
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
    this.panorama = { meta, texture, width: meta.levels[0].width, height: meta.levels[0].height, topLevel: uploaded - 1 };
  }

  // --- colour tables -----------------------------------------------------------------------------

  /** True if the loaded tables serve `state` (spectrum and the Doppler range of its speed). */
  tablesServe(state) {
    if (!shiftsColour(state)) return true;
    const t = this.tables;
    if (!t || t.spectrum !== state.spectrum) return false;
    if (t.code === COLOUR_CODES["dominant-wavelength"]) return true; // its tables do not depend on D
    const [lo, hi] = dopplerRange(state.beta);
    return lo >= t.range[0] && hi <= t.range[1];
  }

  /** Fetch the tables of a spectrum for a bucket of speeds that covers β (rapidity rounded up to 1/8). */
  async loadTables(spectrum, beta) {
    const eta = Math.atanh(Math.min(beta, MAX_BETA));
    // η ≤ atanh(MAX_BETA) ≈ 7.25, so the bucket stays below tanh(7.375) < 1, as the server requires.
    const bucket = Math.max(Math.tanh(Math.ceil(eta * 8 - 1e-9) / 8), beta);
    const r = await fetch(`/api/tables?spectrum=${encodeURIComponent(spectrum)}&beta=${bucket}`);
    if (!r.ok) throw new Error(`tables: ${r.status} ${(await r.text()).trim()}`);
    const meta = await r.json();
    const b = await fetch(meta.url);
    if (!b.ok) throw new Error(`table bytes: ${b.status}`);
    const buffer = await b.arrayBuffer();
    const tables = this._uploadTables(meta, buffer);
    if (this.tables && this.tables !== this.emptyTables) this._deleteTables(this.tables);
    this.tables = tables;
    return tables;
  }

  _uploadTables(meta, buffer) {
    const gl = this.gl;
    const arrays = {};
    for (const a of meta.arrays) {
      const bytes = buffer.slice(a.offset, a.offset + a.length);
      arrays[a.name] = { shape: a.shape, data: a.dtype === "i32" ? new Int32Array(bytes) : new Float32Array(bytes) };
    }
    const get = (name, shape, fill = 0) => arrays[name] || { shape, data: new Float32Array(shape.reduce((x, y) => x * y, 1)).fill(fill) };
    const t = { spectrum: meta.spectrum, code: meta.code, arrays, textures: {} };
    const layout = {
      locus_psi: [get("locus_psi", [2]), 1],
      bin_start: [arrays.bin_start || { shape: [2], data: new Int32Array(2) }, 1],
      segment_inverse: [get("segment_inverse", [1, 3, 3]), 3],
      cmf_nodes: [get("cmf_nodes", [471, 3]), 3],
      cumulative: [get("cumulative", [471, 3]), 3],
      matrices: [get("matrices", [2, 3, 3]), 3],
      chroma: [get("chroma", [3, 2, 2, 2, 3]), 3],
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
      params: get("params", [11]).data,
      table_params: arrays.table_params ? arrays.table_params.data : new Float32Array([0, 1]),
    };
    t.counts = {
      locus_count: layout.locus_psi[0].shape[0],
      bin_count: layout.bin_start[0].shape[0],
      matrix_count: layout.matrices[0].shape[0],
      chroma_res: layout.chroma[0].shape[1],
      chroma_count: layout.chroma[0].shape[3],
    };
    // The Doppler range the ln D tables cover (the shader clamps beyond it: refetch before that).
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

  /** Set every uniform of a view; `target` = {width, height, encode, exposureScale}. */
  _setUniforms(state, target) {
    const gl = this.gl;
    const u = this.uniforms;
    const rad = Math.PI / 180;
    const p = this.panorama;
    const t = shiftsColour(state) ? this.tables : this.emptyTables;
    const shifts = t.code !== COLOUR_CODES.none && shiftsColour(state);
    const rot = orientationMatrix(state.look[0] * rad, state.look[1] * rad, state.look[2] * rad);
    const motion = motionOf(state);
    gl.uniform2f(u.size, target.width, target.height);
    gl.uniform1i(u.projection_code, PROJECTION_CODES[state.projection]);
    gl.uniform1f(u.focal, focalLength(state.projection, target.width, state.fov * rad));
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
    const m3 = (a) => new Float32Array([a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]]);
    gl.uniformMatrix3fv(u.to_xyz, false, m3(t.small.to_xyz));
    gl.uniformMatrix3fv(u.to_rgb, false, m3(t.small.to_rgb));
    gl.uniformMatrix3fv(u.purple_inverse, false, m3(t.small.purple_inverse));
    gl.uniform1fv(u.params, t.small.params);
    gl.uniform2f(u.table_params, t.small.table_params[0], t.small.table_params[1]);
    for (const [name, value] of Object.entries(t.counts)) gl.uniform1i(u[name], value);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, p.texture);
    TABLE_TEXTURES.forEach((name, k) => {
      gl.activeTexture(gl.TEXTURE1 + k);
      gl.bindTexture(gl.TEXTURE_2D, t.textures[name]);
    });
  }

  _draw() {
    const gl = this.gl;
    gl.bindVertexArray(this.vao);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }

  /** Exposure (EV) of a view by terrell's rule: the log-average luminance of a small preview to the key. */
  autoExposureEv(state, aspect) {
    const gl = this.gl;
    let w, h;
    const preview = AUTO_EXPOSURE.preview;
    if (aspect >= 1) { w = preview; h = Math.max(1, Math.round(preview / aspect)); }
    else { w = Math.max(1, Math.round(preview * aspect)); h = preview; }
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
    const target = this.previewTarget;
    gl.bindFramebuffer(gl.FRAMEBUFFER, target.fbo);
    gl.viewport(0, 0, w, h);
    gl.useProgram(this.program);
    this._setUniforms(state, { width: w, height: h, encode: false, exposureScale: 1 });
    this._draw();
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.FLOAT, target.pixels);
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
    return Math.log2(AUTO_EXPOSURE.key / Math.exp(sum / count));
  }

  /** Render `state` to the canvas (its current drawing-buffer size); returns the exposure used (EV). */
  render(state) {
    const gl = this.gl;
    if (!this.panorama) return 0;
    const width = this.canvas.width, height = this.canvas.height;
    const t0 = performance.now();
    const ev = state.exposure === "auto" ? this.autoExposureEv(state, width / height) : state.exposure;
    const t1 = performance.now();
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, width, height);
    gl.useProgram(this.program);
    this._setUniforms(state, { width, height, encode: true, exposureScale: 2 ** ev });
    this._draw();
    // gl.finish alone may return before the GPU process has drawn (Chromium); reading one pixel back
    // waits for the frame, so lastFrameMs is the real draw time (plus one small round trip).
    gl.finish();
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, this.onePixel || (this.onePixel = new Uint8Array(4)));
    const t2 = performance.now();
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
