// The mip pyramid of an 8-bit sRGB panorama the browser decoded, built as terrell.sampling.mipmap builds
// it and sent as terrell.viewer.payloads.pyramid_level_bytes sends it (docs/design.md §2, texels):
//
//   level 0: the file's 8-bit codes;
//   level k+1: the 2×2 box mean of level k in linear light (float32, summed in OpenCV's INTER_AREA
//              order), encoded to the nearest 16-bit sRGB code, and uploaded rounded to 8 bits;
//   a level-1 too large to store (OPTIONS.mips.virtual_level_bytes): its float32 means are kept as
//              they are for level 2 and uploaded as the nearest 8-bit code.
//
// Levels whose size is odd are area-averaged with exact weights in float64 (OpenCV's own order there
// is not reproduced: a 16-bit code may differ by one). Every level halves the height, W = 2H, down to 2×1.

import { OPTIONS } from "./options.js";

const fround = Math.fround;

/** IEC 61966-2-1's curve (colour/transfer.py srgb_decode, srgb_encode), float64; its constants are
 * terrell's (OPTIONS.curves.srgb, from colour/transfer.py's SRGB_*). */
const SRGB = OPTIONS.curves.srgb;
export function srgbDecode(v) {
  return v <= SRGB.encoded_knee ? v / SRGB.slope : ((v + SRGB.offset) / SRGB.scale) ** SRGB.exponent;
}
export function srgbEncode(v) {
  v = Math.min(Math.max(v, 0), 1);
  return v <= SRGB.linear_knee ? SRGB.slope * v : SRGB.scale * v ** (1 / SRGB.exponent) - SRGB.offset;
}

/**
 * The nearest `bits`-bit sRGB code of linear values, round(encode(v)·(2^bits − 1)), by table rather than
 * a power per value (five times faster): code c + 1 starts at decode((c + ½)/top), and a bin of the
 * table (1/2^16 of [0, 1]) says where to start counting (colour/transfer.py srgb8_tables does the same
 * for 8 bits). Values within a few ulps of a threshold (about one in 10⁹) may round the other way.
 */
function encoder(bits) {
  const top = 2 ** bits - 1;
  const thresholds = new Float64Array(top + 1);
  for (let c = 0; c < top; c++) thresholds[c] = srgbDecode((c + 0.5) / top);
  thresholds[top] = Infinity;
  const bins = 1 << 16;
  const starts = new Uint32Array(bins + 1);
  for (let k = 0, c = 0; k <= bins; k++) {
    while (thresholds[c] <= k / bins) c++;
    starts[k] = c;
  }
  return (v) => {
    if (!(v > 0)) return 0;
    if (v >= 1) return top;
    let c = starts[Math.floor(v * bins)];
    while (v >= thresholds[c]) c++;
    return c;
  };
}
let encode8 = null;
let encode16 = null;

/** Linear float32 value of every code of `bits` bits (sampling/mipmap.py _decode_tables). */
function decodeTable(bits) {
  const top = 2 ** bits - 1;
  const table = new Float32Array(top + 1);
  for (let c = 0; c <= top; c++) table[c] = srgbDecode(c / top);
  return table;
}
let decode8 = null;
let decode16 = null;

/** The level sizes of a W = 2H panorama, (W, H) each, down to 2×1. */
export function levelSizes(width, height) {
  const sizes = [[width, height]];
  while (height > 1) {
    height = Math.max(1, height >> 1);
    sizes.push([2 * height, height]);
  }
  return sizes;
}

/**
 * The levels of an 8-bit sRGB panorama from its RGBA codes (an ImageData's data), each
 * `{width, height, format: "srgb8", data: Uint8Array of RGB codes}`, from the first level at most
 * `maxWidth` wide down to 2×1.
 */
export function srgb8Levels(rgba, width, height, maxWidth = Infinity) {
  if (width !== 2 * height) throw new Error(`an equirectangular panorama must be 2:1 (width = 2 × height), got ${width}×${height}`);
  decode8 = decode8 || decodeTable(8);
  decode16 = decode16 || decodeTable(16);
  encode8 = encode8 || encoder(8);
  encode16 = encode16 || encoder(16);
  const sizes = levelSizes(width, height);
  const virtual = height >= 4 && height % 2 === 0 && (height >> 1) * height * 3 * 2 > OPTIONS.mips.virtual_level_bytes;
  const out = [];
  // Level 0's codes as RGB, for the GPU.
  const codes0 = new Uint8Array(width * height * 3);
  for (let i = 0, j = 0; i < codes0.length; i += 3, j += 4) {
    codes0[i] = rgba[j];
    codes0[i + 1] = rgba[j + 1];
    codes0[i + 2] = rgba[j + 2];
  }
  if (width <= maxWidth) out.push({ width, height, format: "srgb8", data: codes0 });
  // Each level from the linear values of the one before (level 0's straight from its codes, by table).
  let linear = null;
  for (let k = 1; k < sizes.length; k++) {
    const [w, h] = sizes[k];
    const [pw, ph] = sizes[k - 1];
    const even = pw === 2 * w && ph === 2 * h;
    const means = k === 1
      ? (even ? boxMeans(codes0, pw, ph, decode8) : areaMeans(linearOf(codes0, decode8), pw, ph, w, h))
      : (even ? boxMeans(linear, pw, ph, null) : areaMeans(linear, pw, ph, w, h));
    const bytes = new Uint8Array(means.length);
    if (k === 1 && virtual) {
      // Not stored by terrell: its float32 means feed the next level, and go up as 8-bit codes.
      for (let i = 0; i < means.length; i++) bytes[i] = encode8(means[i]);
      linear = means;
    } else {
      // The nearest 16-bit code, uploaded rounded to 8 bits; the next level reads its linear value.
      linear = means;
      for (let i = 0; i < means.length; i++) {
        const code = encode16(means[i]);
        bytes[i] = Math.floor((code * 255 + 32767) / 65535);
        linear[i] = decode16[code];
      }
    }
    if (w <= maxWidth) out.push({ width: w, height: h, format: "srgb8", data: bytes });
  }
  return out;
}

function linearOf(codes, table) {
  const out = new Float32Array(codes.length);
  for (let i = 0; i < codes.length; i++) out[i] = table[codes[i]];
  return out;
}

/** 2×2 means in float32, summed as OpenCV's INTER_AREA sums them: ((top-left + top-right) +
 * bottom-left) + bottom-right; of `src`'s values, or of `table[src]` (codes through their decoding
 * table: level 0 is never widened to float whole). Two loops rather than one with a test inside. */
function boxMeans(src, w, h, table) {
  const ow = w >> 1, oh = h >> 1;
  const out = new Float32Array(ow * oh * 3);
  const row = w * 3;
  for (let y = 0; y < oh; y++) {
    const a = 2 * y * row;
    const b = a + row;
    let o = y * ow * 3;
    if (table) {
      for (let i = 0; i < row; i += 6) {
        for (let c = 0; c < 3; c++) {
          const j = i + c;
          out[o++] = fround(fround(fround(fround(table[src[a + j]] + table[src[a + j + 3]]) + table[src[b + j]]) + table[src[b + j + 3]]) * 0.25);
        }
      }
    } else {
      for (let i = 0; i < row; i += 6) {
        for (let c = 0; c < 3; c++) {
          const j = i + c;
          out[o++] = fround(fround(fround(fround(src[a + j] + src[a + j + 3]) + src[b + j]) + src[b + j + 3]) * 0.25);
        }
      }
    }
  }
  return out;
}

/** Exact area weights for sizes that do not halve (odd sizes), summed in float64. */
function areaMeans(src, w, h, ow, oh) {
  const out = new Float32Array(ow * oh * 3);
  const sx = w / ow, sy = h / oh;
  const spans = (n, scale, size) => {
    const list = [];
    for (let d = 0; d < n; d++) {
      const lo = d * scale, hi = Math.min((d + 1) * scale, size);
      const taps = [];
      for (let s = Math.floor(lo); s < Math.ceil(hi); s++) taps.push([s, (Math.min(hi, s + 1) - Math.max(lo, s)) / scale]);
      list.push(taps);
    }
    return list;
  };
  const xs = spans(ow, sx, w), ys = spans(oh, sy, h);
  for (let y = 0; y < oh; y++) {
    for (let x = 0; x < ow; x++) {
      for (let c = 0; c < 3; c++) {
        let sum = 0;
        for (const [yy, wy] of ys[y]) for (const [xx, wx] of xs[x]) sum += wy * wx * src[(yy * w + xx) * 3 + c];
        out[(y * ow + x) * 3 + c] = sum;
      }
    }
  }
  return out;
}
