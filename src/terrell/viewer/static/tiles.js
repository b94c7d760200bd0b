// A tiled panorama streamed as the view needs it (virtual texturing): terrell/viewer/site.py describes
// the tile set (its levels finer than a small base, in tiles with a border of OPTIONS.tiles.border
// texels), renderer.js keeps the base whole (with its mips, always loaded) and this module the rest:
//
//   the plan: for a grid of screen cells (OPTIONS.tiles.cells), the level each needs from the local
//             aberration scale. Aberration is conformal with scale D (docs/design.md §10): an output
//             pixel spanning 1/ρ′ rad of the observer's sky spans 1/(Dρ′) of the panorama, so a cell
//             needs ρ = D·ρ′ texels per radian (the most over its sample points, terrell.plan.density's
//             required_along), and level L serves it where its W_L/2π ≥ ρ: the coarsest such level,
//             level 0 where none is, no tile where the base is fine enough. The cell asks for the
//             tiles under its points at that level and at the next coarser one (the trilinear blend's),
//             weighted by how many points see them, the needed level's twice its parent's;
//   the fetches: the most wanted missing tiles first, at most OPTIONS.tiles.max_fetches in flight;
//   the atlas:   one texture of slots, each a tile and its border (so bilinear taps never cross into a
//                neighbour's slot), the least recently seen tile evicted when a slot is needed;
//   the page table: an integer texture, a texel a tile of each level, holding slot·32 + the level of
//                the finest resident tile over it (its own, or an ancestor's), or −1 where only the base
//                is: render.frag.glsl's tiled_bilinear reads it, so nothing is ever black and the
//                picture sharpens as tiles arrive.

import { OPTIONS } from "./options.js";

const TILES = OPTIONS.tiles;
/** A page-table entry is slot·LEVEL_CODES + resident level (render.frag.glsl's PAGE_LEVEL_CODES). */
export const LEVEL_CODES = 32;
/** Milliseconds before a tile whose fetch failed is asked for again. */
const RETRY_MS = 2000;
/** Weight of the parent level's tiles against the needed level's (closeness to the needed level). */
const PARENT_WEIGHT = 0.5;

const key = (level, x, y) => `${level}/${x}/${y}`;

/** Camera-space unit ray through image point (x, y) (rows downwards) of intrinsics k = [f_x, f_y, p_x,
 * p_y] for projection `code` (render.frag.glsl camera_ray_scalar), or null where it sees nothing. */
export function cameraRayOf(code, x, y, width, height, k) {
  if (code === OPTIONS.codes.projection.equirect) {
    const lon = (2 * Math.PI * x) / width - Math.PI;
    const lat = 0.5 * Math.PI - (Math.PI * y) / height;
    return [Math.cos(lat) * Math.sin(lon), Math.sin(lat), Math.cos(lat) * Math.cos(lon)];
  }
  const f = k[0];
  const cx = x - k[2];
  let cy = k[3] - y;
  if (code === OPTIONS.codes.projection.perspective) {
    cy *= f / k[1];
    const inv = 1 / Math.hypot(cx, cy, f);
    return [cx * inv, cy * inv, f * inv];
  }
  const r = Math.hypot(cx, cy);
  let alpha;
  if (code === OPTIONS.codes.projection["fisheye-equidistant"]) alpha = r / f;
  else {
    const s = r / (2 * f);
    if (s > 1) return null;
    alpha = 2 * Math.asin(s);
  }
  if (alpha > Math.PI) return null;
  if (r === 0) return [0, 0, 1];
  const s = Math.sin(alpha) / r;
  return [cx * s, cy * s, Math.cos(alpha)];
}

/** The output's pixels per radian along camera-space unit ray l: the finer of its two local densities
 * (terrell.plan.density.output_density). */
export function outputDensity(code, l, width, height, k) {
  const codes = OPTIONS.codes.projection;
  if (code === codes.equirect) return Math.max(width / (2 * Math.PI), height / Math.PI);
  const [fx, fy] = k;
  if (code === codes.perspective) {
    // 1/σ_min of the pixel → ray Jacobian (plan/density.py _perspective_density).
    const [lx, ly, lz] = l;
    if (!(lz > 0)) return Infinity;
    const a = ((1 - lx * lx) * lz * lz) / (fx * fx);
    const b = ((1 - ly * ly) * lz * lz) / (fy * fy);
    const c = (lx * ly * lz * lz) / (fx * fy);
    const largest = 0.5 * (a + b) + Math.hypot(0.5 * (a - b), c);
    return (Math.sqrt(largest) * (fx * fy)) / lz ** 3;
  }
  const alpha = Math.atan2(Math.hypot(l[0], l[1]), l[2]);
  if (code === codes["fisheye-equidistant"]) return alpha > 0 ? (fx * alpha) / Math.sin(alpha) : fx;
  return fx / Math.cos(0.5 * alpha);
}

/** The motion's aberration of world direction d (common.glsl rest_direction_scalar, split form) and
 * its Doppler factor D = γ((1 − β) + βu): [object-frame direction, D]. */
export function aberrate(d, motion) {
  const { heading: n, speed: b, oneMinusSpeed: omb, gamma: g } = motion;
  const e0 = d[0] - n[0], e1 = d[1] - n[1], e2 = d[2] - n[2];
  const u = 0.5 * (e0 * e0 + e1 * e1 + e2 * e2);
  const c = 1 - u;
  const q = omb + b * u;
  const across = 1 / (g * q), along = (omb - u) / q;
  return [[(d[0] - c * n[0]) * across + along * n[0], (d[1] - c * n[1]) * across + along * n[1], (d[2] - c * n[2]) * across + along * n[2]], g * q];
}

/** Level-0 texel coordinates of object-frame direction d (common.glsl direction_to_equirect_scalar). */
function equirectOf(d, width, height) {
  const lon = Math.atan2(d[0], d[2]);
  const lat = Math.asin(Math.min(1, Math.max(-1, d[1])));
  return [(lon + Math.PI) * (width / (2 * Math.PI)), (0.5 * Math.PI - lat) * (height / Math.PI)];
}

export class TileSet {
  /**
   * @param gl the renderer's WebGL2 context
   * @param entry site.json's panorama entry (its `tiles`)
   * @param site the Site (site.js) that fetches the tiles
   * @param onChange called when a tile arrived (a frame should be drawn)
   */
  constructor(gl, entry, site, onChange = () => {}) {
    const tiles = entry.tiles;
    if (tiles.levels.length > TILES.max_levels) throw new Error(`a tile set of ${tiles.levels.length} levels: at most ${TILES.max_levels}`);
    if (tiles.levels.some((level) => level.format !== tiles.format)) throw new Error("a tile set's levels must share one format");
    this.gl = gl;
    this.site = site;
    this.onChange = onChange;
    this.entry = tiles;
    this.levels = tiles.levels;
    this.border = tiles.border;
    this.width = entry.width;
    this.height = entry.height;
    /** Texels per radian of each tiled level and of the base (W/2π): the plan's comparison. */
    this.densities = [...this.levels, entry.levels[0]].map((level) => level.width / (2 * Math.PI));
    this.slotWidth = Math.max(...this.levels.map((l) => l.tile_width)) + 2 * this.border;
    this.slotHeight = Math.max(...this.levels.map((l) => l.tile_height)) + 2 * this.border;
    const side = Math.min(TILES.atlas_side, gl.getParameter(gl.MAX_TEXTURE_SIZE));
    this.atlasColumns = Math.floor(side / this.slotWidth);
    this.atlasRows = Math.floor(side / this.slotHeight);
    this.slotCount = this.atlasColumns * this.atlasRows;
    if (this.slotCount < 1) throw new Error(`tiles of ${this.slotWidth - 2 * this.border} texels do not fit a ${side}-texel texture`);
    this.srgb = tiles.format === "srgb8";
    this.atlas = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.atlas);
    gl.texStorage2D(gl.TEXTURE_2D, 1, this.srgb ? gl.SRGB8 : gl.RGB16F, this.atlasColumns * this.slotWidth, this.atlasRows * this.slotHeight);
    for (const [name, value] of [["MIN_FILTER", gl.LINEAR], ["MAG_FILTER", gl.LINEAR], ["WRAP_S", gl.CLAMP_TO_EDGE], ["WRAP_T", gl.CLAMP_TO_EDGE]]) {
      gl.texParameteri(gl.TEXTURE_2D, gl[`TEXTURE_${name}`], value);
    }
    // The page table: level l's rows of tiles from pageRows[l] on, a texel a tile.
    this.pageRows = [];
    let rows = 0;
    for (const level of this.levels) {
      this.pageRows.push(rows);
      rows += level.rows;
    }
    this.pageWidth = Math.max(1, ...this.levels.map((l) => l.columns));
    this.pageHeight = Math.max(1, rows);
    this.page = new Int32Array(this.pageWidth * this.pageHeight).fill(-1);
    this.pageTexture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.pageTexture);
    gl.texStorage2D(gl.TEXTURE_2D, 1, gl.R32I, this.pageWidth, this.pageHeight);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    this.pageDirty = true;
    this.reset();
  }

  /** Drop every resident tile, forget the log and abandon the fetches in flight (a test's cold start). */
  reset() {
    if (this.inFlight) for (const { controller } of this.inFlight.values()) controller.abort();
    this.resident = new Map(); // key → slot
    this.slotKeys = new Array(this.slotCount).fill(null);
    this.slotSeen = new Float64Array(this.slotCount).fill(-1); // frame in which each slot was last wanted
    this.inFlight = new Map(); // key → {controller}
    this.failed = new Map(); // key → time (ms) before which it is not asked for again
    this.frame = 0;
    /** Every fetch started, in order: [level, x, y] (the tests read it). */
    this.requested = [];
    this.lastPlan = null;
    this.pageDirty = true;
  }

  /** The level each cell of a `width` × `height` view needs and the tiles it wants (module comment):
   * {columns, rows, levels: cell levels row-major (tiled level, or levels.length for the base),
   * wanted: Map key → {level, x, y, weight}}. */
  plan(view, motion, width, height) {
    const [columns, rows] = TILES.cells;
    const samples = TILES.cell_samples;
    const base = this.levels.length;
    const levels = new Array(columns * rows).fill(base);
    const wanted = new Map();
    const want = (level, uv, weight) => {
      const info = this.levels[level];
      const u = (uv[0] * info.width) / this.width, v = (uv[1] * info.height) / this.height;
      const x = Math.min(info.columns - 1, Math.max(0, Math.floor(u / info.tile_width)));
      const y = Math.min(info.rows - 1, Math.max(0, Math.floor(v / info.tile_height)));
      const k = key(level, x, y);
      const item = wanted.get(k);
      if (item) item.weight += weight;
      else wanted.set(k, { level, x, y, weight });
    };
    const rot = view.rotation;
    for (let cy = 0; cy < rows; cy++) {
      for (let cx = 0; cx < columns; cx++) {
        // The cell's points, edge to edge, and the density each needs: ρ = D·ρ′.
        const points = [];
        let needed = 0;
        for (let j = 0; j < samples; j++) {
          for (let i = 0; i < samples; i++) {
            const x = ((cx + i / (samples - 1)) * width) / columns;
            const y = ((cy + j / (samples - 1)) * height) / rows;
            const ray = cameraRayOf(view.projectionCode, x, y, width, height, view.camera);
            if (!ray) continue;
            const world = [0, 1, 2].map((r) => rot[r][0] * ray[0] + rot[r][1] * ray[1] + rot[r][2] * ray[2]);
            const [d, doppler] = aberrate(world, motion);
            needed = Math.max(needed, doppler * outputDensity(view.projectionCode, ray, width, height, view.camera));
            points.push(equirectOf(d, this.width, this.height));
          }
        }
        if (points.length === 0) continue;
        // The coarsest level with at least ρ texels per radian (level 0 if none has).
        let level = 0;
        while (level < base && this.densities[level + 1] >= needed) level++;
        levels[cy * columns + cx] = level;
        if (level >= base) continue;
        const weight = 1 / (samples * samples);
        for (const uv of points) {
          want(level, uv, weight);
          if (level + 1 < base) want(level + 1, uv, PARENT_WEIGHT * weight);
        }
      }
    }
    return { columns, rows, levels, wanted };
  }

  /** One frame's work before drawing `views` (each with its viewport and camera) of the state's
   * `motion`: plan them, mark their resident tiles seen, start the most wanted fetches, and upload the
   * page table if it changed. */
  update(views, motion) {
    this.frame += 1;
    const wanted = new Map();
    let plan = null;
    for (const view of views) {
      const [, , w, h] = view.viewport;
      plan = this.plan(view, motion, w, h);
      for (const [k, item] of plan.wanted) {
        const had = wanted.get(k);
        if (had) had.weight += item.weight;
        else wanted.set(k, { ...item });
      }
    }
    this.lastPlan = plan && { columns: plan.columns, rows: plan.rows, levels: plan.levels, wanted: [...wanted.values()] };
    const now = performance.now();
    const missing = [];
    for (const [k, item] of wanted) {
      const slot = this.resident.get(k);
      if (slot !== undefined) this.slotSeen[slot] = this.frame;
      else if (!this.inFlight.has(k) && !(this.failed.get(k) > now)) missing.push(item);
    }
    missing.sort((a, b) => b.weight - a.weight || a.level - b.level || a.y - b.y || a.x - b.x);
    for (const item of missing) {
      if (this.inFlight.size >= TILES.max_fetches) break;
      this._fetch(item);
    }
    if (this.pageDirty) this._writePageTable();
  }

  /** Whether nothing is in flight. */
  idle() {
    return this.inFlight.size === 0;
  }

  report() {
    const unkey = (k) => k.split("/").map(Number);
    return {
      plan: this.lastPlan && { ...this.lastPlan, wanted: this.lastPlan.wanted.map((t) => [t.level, t.x, t.y, t.weight]) },
      requested: this.requested.slice(),
      resident: [...this.resident.keys()].map(unkey),
      inFlight: [...this.inFlight.keys()].map(unkey),
      slots: this.slotCount,
      baseLevel: this.levels.length,
    };
  }

  _fetch({ level, x, y }) {
    const k = key(level, x, y);
    const info = this.levels[level];
    const w = Math.min(info.tile_width, info.width - x * info.tile_width) + 2 * this.border;
    const h = Math.min(info.tile_height, info.height - y * info.tile_height) + 2 * this.border;
    const controller = new AbortController();
    this.inFlight.set(k, { controller });
    this.requested.push([level, x, y]);
    const entry = {
      url: this.entry.url.replace("{level}", level).replace("{x}", x).replace("{y}", y),
      encoding: this.entry.encoding,
      element_bytes: this.entry.element_bytes,
      length: w * h * 3 * this.entry.element_bytes,
    };
    this.site.bytes(entry, { signal: controller.signal })
      .then((buffer) => {
        if (this.inFlight.get(k)?.controller !== controller) return; // reset since
        this.inFlight.delete(k);
        this._upload(k, w, h, this.srgb ? new Uint8Array(buffer) : new Uint16Array(buffer));
        this.onChange();
      })
      .catch(() => {
        if (this.inFlight.get(k)?.controller !== controller) return;
        // A tile that failed is drawn from its ancestors; it is asked for again a while later.
        this.inFlight.delete(k);
        this.failed.set(k, performance.now() + RETRY_MS);
        setTimeout(() => this.onChange(), RETRY_MS);
        this.onChange();
      });
  }

  /** Put a tile into a free slot, or the least recently wanted one's (never one wanted this frame). */
  _upload(k, w, h, data) {
    let slot = this.slotKeys.indexOf(null);
    if (slot < 0) {
      slot = 0;
      for (let s = 1; s < this.slotCount; s++) if (this.slotSeen[s] < this.slotSeen[slot]) slot = s;
      if (this.slotSeen[slot] >= this.frame) {
        // The atlas holds only tiles this view wants: this one waits (its ancestors stand in).
        this.failed.set(k, performance.now() + RETRY_MS);
        return;
      }
      this.resident.delete(this.slotKeys[slot]);
    }
    const gl = this.gl;
    gl.bindTexture(gl.TEXTURE_2D, this.atlas);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    const sx = (slot % this.atlasColumns) * this.slotWidth, sy = Math.floor(slot / this.atlasColumns) * this.slotHeight;
    gl.texSubImage2D(gl.TEXTURE_2D, 0, sx, sy, w, h, gl.RGB, this.srgb ? gl.UNSIGNED_BYTE : gl.HALF_FLOAT, data);
    this.slotKeys[slot] = k;
    this.slotSeen[slot] = this.frame;
    this.resident.set(k, slot);
    this.pageDirty = true;
  }

  /** Each tile's entry: its own slot where resident, else its parent's entry (the coarser level's
   * tile over its centre), −1 under the coarsest tiled level (the base). */
  _writePageTable() {
    const page = this.page;
    for (let l = this.levels.length - 1; l >= 0; l--) {
      const info = this.levels[l];
      const parent = this.levels[l + 1];
      for (let y = 0; y < info.rows; y++) {
        for (let x = 0; x < info.columns; x++) {
          const slot = this.resident.get(key(l, x, y));
          let entry = -1;
          if (slot !== undefined) entry = slot * LEVEL_CODES + l;
          else if (parent) {
            const px = Math.min(parent.columns - 1, Math.floor((((x + 0.5) * info.tile_width * parent.width) / info.width) / parent.tile_width));
            const py = Math.min(parent.rows - 1, Math.floor((((y + 0.5) * info.tile_height * parent.height) / info.height) / parent.tile_height));
            entry = page[(this.pageRows[l + 1] + py) * this.pageWidth + px];
          }
          page[(this.pageRows[l] + y) * this.pageWidth + x] = entry;
        }
      }
    }
    const gl = this.gl;
    gl.bindTexture(gl.TEXTURE_2D, this.pageTexture);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 4);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, this.pageWidth, this.pageHeight, gl.RED_INTEGER, gl.INT, page);
    this.pageDirty = false;
  }

  /** The shader's uniforms of the tile set (render.frag.glsl's tiled_*). */
  setUniforms(u) {
    const gl = this.gl;
    gl.uniform1i(u.tile_levels, this.levels.length);
    const info = new Float32Array(4 * TILES.max_levels);
    const rows = new Int32Array(TILES.max_levels);
    this.levels.forEach((l, k) => {
      info.set([l.width, l.height, l.tile_width, l.tile_height], 4 * k);
      rows[k] = this.pageRows[k];
    });
    gl.uniform4fv(u.tile_level, info);
    gl.uniform1iv(u.page_row, rows);
    gl.uniform2f(u.slot_size, this.slotWidth, this.slotHeight);
    gl.uniform1i(u.atlas_columns, this.atlasColumns);
    gl.uniform2f(u.atlas_size, this.atlasColumns * this.slotWidth, this.atlasRows * this.slotHeight);
  }

  dispose() {
    for (const { controller } of this.inFlight.values()) controller.abort();
    this.inFlight.clear();
    this.gl.deleteTexture(this.atlas);
    this.gl.deleteTexture(this.pageTexture);
  }
}
