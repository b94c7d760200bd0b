// The viewer's site: its description (data/site.json) and its data files, fetched by URLs relative to
// the page, so that a static folder anywhere is the whole viewer (terrell/viewer/site.py lays it out;
// `terrell export` writes it, `terrell view` serves it).
//
//   the panorama: a JPEG or PNG the browser decodes (mips built by mips.js), or its mip levels, or a
//                 tiled one's small base levels and its tile set (streamed by tiles.js);
//   the colour tables: each spectral model's fixed arrays, and its table over ln D in files of a few
//                      nodes of the global grid, fetched as a view's speed needs them;
//   the sky: the stars and the Planck table.

import { OPTIONS } from "./options.js";
import { srgb8Levels } from "./mips.js";

/** Where data/site.json is, relative to the page. */
const SITE_JSON = "data/site.json";

/** The first bytes of a gzip stream (RFC 1952). */
const GZIP_MAGIC = [0x1f, 0x8b];

export class Site {
  constructor(description, base) {
    this.description = description;
    this.base = base;
    this.chunks = new Map(); // table file URL → Promise of its Float32Array
    this.sky = null;
  }

  /** The site of the page at `base` (default: the page's own folder). */
  static async load(base = new URL(".", document.baseURI).href) {
    const r = await fetch(new URL(SITE_JSON, base));
    if (!r.ok) throw new Error(`${SITE_JSON}: ${r.status} ${(await r.text()).trim()}`);
    const description = await r.json();
    if (description.format !== OPTIONS.site_format) {
      throw new Error(`${SITE_JSON} is of format ${description.format}, this page reads format ${OPTIONS.site_format}: export the site again`);
    }
    return new Site(description, base);
  }

  url(path) {
    return new URL(path, this.base).href;
  }

  /** A data file's decoded bytes (ArrayBuffer): as stored, or inflated and its bytes put back in order
   * (`init`: fetch's options, e.g. an abort signal). */
  async bytes(entry, init = {}) {
    const r = await fetch(this.url(entry.url), init);
    if (!r.ok) throw new Error(`${entry.url}: ${r.status} ${(await r.text()).trim()}`);
    let buffer = await r.arrayBuffer();
    if (entry.encoding === "shuffle-gzip") {
      const head = new Uint8Array(buffer, 0, Math.min(2, buffer.byteLength));
      // A host may already have inflated it (a .bin sent with Content-Encoding: gzip).
      if (head[0] === GZIP_MAGIC[0] && head[1] === GZIP_MAGIC[1]) buffer = await inflate(buffer);
      buffer = unshuffle(new Uint8Array(buffer), entry.element_bytes).buffer;
    } else if (entry.encoding !== "raw") {
      throw new Error(`${entry.url}: unknown encoding ${entry.encoding}`);
    }
    if (entry.length !== undefined && buffer.byteLength !== entry.length) {
      throw new Error(`${entry.url}: ${buffer.byteLength} bytes, expected ${entry.length}`);
    }
    return buffer;
  }

  // --- the panorama ------------------------------------------------------------------------------

  /** The levels of a panorama entry (site.json's, or an upload's) from the first at most `maxWidth`
   * wide: `{meta: {name, width, height, format}, levels: [{width, height, format, data}]}`. */
  async panorama(entry = this.description.panorama, maxWidth = Infinity) {
    if (entry.image) {
      const r = await fetch(this.url(entry.image.url));
      if (!r.ok) throw new Error(`${entry.image.url}: ${r.status}`);
      return decodedPanorama(await r.blob(), entry.name, maxWidth);
    }
    let first = entry.levels.findIndex((level) => level.width <= maxWidth);
    if (first < 0) first = entry.levels.length - 1;
    // A tiled panorama's base is small (OPTIONS.tiles.base_max_width) and held whole: its chain of
    // levels starts there, below the tiles (tiles.js).
    if (entry.tiles) first = 0;
    const chosen = entry.levels.slice(first);
    const buffers = await Promise.all(chosen.map((level) => this.bytes(level)));
    const levels = chosen.map((level, k) => ({
      width: level.width,
      height: level.height,
      format: level.format,
      data: level.format === "srgb8" ? new Uint8Array(buffers[k]) : new Uint16Array(buffers[k]),
    }));
    if (entry.tiles) {
      // The whole panorama's size; its finer levels stream as tiles (renderer.js, tiles.js).
      return { meta: { name: entry.name, width: entry.width, height: entry.height, format: levels[0].format }, levels, tiles: entry };
    }
    return { meta: { name: entry.name, width: levels[0].width, height: levels[0].height, format: levels[0].format }, levels };
  }

  // --- the colour tables -------------------------------------------------------------------------

  /** The colour stage's arrays of `spectrum` for Doppler factors in [lo, hi]: `{spectrum, code,
   * arrays: {name: {shape, data}}}`, with its table over ln D on the nodes that cover the range and
   * `table_params` = [ln D of the first node, 1/step], as terrell.colour.shift_tables.ColourShift holds them. */
  async tables(spectrum, lo, hi) {
    const model = this.description.tables[spectrum];
    if (!model) throw new Error(`the site has no tables for ${spectrum}`);
    const arrays = {};
    if (model.file) {
      if (!model.fixed) model.fixed = this.bytes(model.file);
      const buffer = await model.fixed;
      for (const a of model.arrays) {
        const Type = a.dtype === "i32" ? Int32Array : Float32Array;
        arrays[a.name] = { shape: a.shape, data: new Type(buffer, a.offset, a.length / 4) };
      }
    }
    const table = model.log_table;
    if (table) {
      const [first, last] = logGrid(lo, hi, table);
      const nodeSize = table.node_shape.reduce((x, y) => x * y, 1);
      const data = new Float32Array((last - first + 1) * nodeSize);
      const needed = table.chunks.filter((c) => c.first + c.count > first && c.first <= last);
      const parts = await Promise.all(needed.map((chunk) => this._chunk(chunk)));
      needed.forEach((chunk, k) => {
        const from = Math.max(first, chunk.first), to = Math.min(last, chunk.first + chunk.count - 1);
        data.set(parts[k].subarray((from - chunk.first) * nodeSize, (to - chunk.first + 1) * nodeSize), (from - first) * nodeSize);
      });
      arrays[table.name] = { shape: [last - first + 1, ...table.node_shape], data };
      arrays.table_params = { shape: [2], data: new Float32Array([first * table.step, 1 / table.step]) };
      // The whole grid's range of D: beyond it the colour is frozen at the end value.
      return { spectrum, code: model.code, arrays, extent: [Math.exp(table.first * table.step), Math.exp(table.last * table.step)] };
    }
    return { spectrum, code: model.code, arrays };
  }

  _chunk(chunk) {
    if (!this.chunks.has(chunk.url)) {
      const promise = this.bytes(chunk).then((buffer) => new Float32Array(buffer));
      promise.catch(() => this.chunks.delete(chunk.url)); // a failed fetch is tried again next time
      this.chunks.set(chunk.url, promise);
    }
    return this.chunks.get(chunk.url);
  }

  // --- the sky -----------------------------------------------------------------------------------

  /** The stars and the Planck table: `{meta, arrays: {name: Float32Array}}` (payloads.py sky_payload). */
  async skyData() {
    if (!this.sky) {
      this.sky = (async () => {
        const entry = this.description.sky;
        const r = await fetch(this.url(entry.description));
        if (!r.ok) throw new Error(`${entry.description}: ${r.status} ${(await r.text()).trim()}`);
        const meta = await r.json();
        const buffer = await this.bytes(entry.file);
        const arrays = Object.fromEntries(meta.arrays.map((a) => [a.name, new Float32Array(buffer, a.offset, a.length / 4)]));
        return { meta, arrays };
      })();
      this.sky.catch(() => { this.sky = null; });
    }
    return this.sky;
  }
}

/** Nodes [first, last] of the global ln D grid (k·step, |k| ≤ limit) that cover [lo, hi], at least two
 * (colour/shift_tables.py log_grid). */
export function logGrid(lo, hi, table) {
  const { step, first: start, last: end } = table;
  const first = Math.max(start, Math.min(end - 1, Math.floor(Math.log(Math.max(lo, 1e-300)) / step)));
  const last = Math.min(end, Math.max(first + 1, Math.ceil(Math.log(Math.max(hi, 1e-300)) / step)));
  return [first, last];
}

/** A JPEG or PNG panorama decoded by the browser (its 8-bit codes, no colour management, no EXIF
 * turn: terrell's decoder reads them so) and its mips (mips.js). */
export async function decodedPanorama(blob, name, maxWidth = Infinity) {
  let bitmap;
  try {
    bitmap = await createImageBitmap(blob, { colorSpaceConversion: "none", premultiplyAlpha: "none", imageOrientation: "none" });
  } catch (e) {
    throw new Error(`the browser cannot decode it (${e.message})`);
  }
  const { width, height } = bitmap;
  if (width !== 2 * height) {
    bitmap.close();
    throw new Error(`it is ${width}×${height}: an equirectangular panorama must be 2:1 (width = 2 × height)`);
  }
  const canvas = new OffscreenCanvas(width, height);
  const context = canvas.getContext("2d", { willReadFrequently: true });
  context.drawImage(bitmap, 0, 0);
  bitmap.close();
  const rgba = context.getImageData(0, 0, width, height).data;
  const levels = srgb8Levels(rgba, width, height, maxWidth);
  return { meta: { name, width: levels[0].width, height: levels[0].height, format: "srgb8" }, levels };
}

async function inflate(buffer) {
  const stream = new Blob([buffer]).stream().pipeThrough(new DecompressionStream("gzip"));
  return new Response(stream).arrayBuffer();
}

/** The inverse of site.py encode_file's regrouping: byte k of element i back at i·n + k. */
function unshuffle(bytes, n) {
  if (n === 1) return bytes;
  const count = bytes.length / n;
  const out = new Uint8Array(bytes.length);
  for (let k = 0; k < n; k++) {
    const plane = bytes.subarray(k * count, (k + 1) * count);
    for (let i = 0; i < count; i++) out[i * n + k] = plane[i];
  }
  return out;
}
