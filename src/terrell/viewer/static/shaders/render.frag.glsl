#version 300 es
// terrell's render loop per pixel, on the GPU: a line-by-line port of
// src/terrell/render/loop.py (render_kernel, _sample, _tonemap), with the same symbols and the
// conventions of docs/design.md (y up, z forward, x right; view directions, not propagation directions):
//
//   pixel → camera ray (projections/camera.py camera_ray_scalar / camera_ray_differential_scalar)
//         → observer frame (rot: camera → world)
//         → object frame (physics/kernels.py rest_direction_scalar), Doppler factor D
//         → panorama lookup filtered by the footprint carried through the exact Jacobian of the
//           aberration (rest_direction_differential_scalar, _texel_derivative)
//         → colour stage (colour/kernels.py, colour/shift_stage.py shift_colour_scalar), reading the
//           very tables the CPU renderer reads (exported by the Python server as float textures)
//         → D^radiance_power → gamut map → exposure → tone map → 8-bit sRGB (IEC 61966-2-1).
//
// With a sky (render/renderer.py _SkyComposite) the same shader draws three passes' first and last:
// the panorama (times its declared radiance) plus the CMB, linear, into a float target; then
// stars.vert.glsl/stars.frag.glsl add the stars; then `present` tone-maps and encodes the sum.
//
// The GPU computes in float32 and samples a half-float copy of terrell's own mip pyramid.
precision highp float;
precision highp int;
precision highp sampler2D;
precision highp isampler2D;

// --- view -------------------------------------------------------------------------------------
uniform vec2 size;              // output size in pixels (width, height)
uniform int projection_code;    // PROJECTION_PERSPECTIVE, _EQUIRECT, _FISHEYE_EQUIDISTANT, _FISHEYE_EQUISOLID
uniform vec4 camera;            // intrinsics (f_x, f_y, p_x, p_y) in pixels (projections/camera.py camera_intrinsics):
                                // a perspective view's focal lengths and principal point; a fisheye's f and centre
uniform mat3 rot;               // camera → world (observer frame), orientation_matrix(yaw, pitch, roll)
uniform vec3 heading;           // unit direction of the observer's motion in the object frame
uniform float speed;            // β = tanh η
uniform float one_minus_speed;  // 1 − β = 2/(e^{2η} + 1), exact (not 1 − speed in float32)
uniform float gamma;            // γ = cosh η
uniform float radiance_power;   // searchlight exponent: 0 (geometry, doppler) or −4 (searchlight, full)
uniform int colour_code;        // COLOUR_NONE, _DOMINANT_WAVELENGTH, _MATRIX, _CHROMA_TABLE
uniform bool keep_luminance;    // effects=doppler: the colour change at the rest luminance
uniform bool gamut;             // gamut-map each sample (colour shifted)
uniform float exposure_scale;   // 2^EV
uniform int tonemap_code;       // TONEMAP_CLIP, _REINHARD, _ACES
uniform bool encode;            // true: tone map + sRGB 8 bit; false: linear radiance (alpha = seen)
uniform int sampling_code;      // SAMPLING_BILINEAR, _TRILINEAR, _ANISOTROPIC (terrell's), _GPU (textureGrad),
                                // _BICUBIC, _LANCZOS (terrell.options.viewer_sampling's codes)
uniform int max_aniso;          // most anisotropic taps per lookup
uniform vec2 origin;            // the image's first pixel in the target (a padded sky target: its pad)

// --- sky (render/sky_composite.py): the CMB, added to the panorama in absolute units, and the last pass -----
uniform bool cmb;               // add the cosmic microwave background
uniform float cmb_temperature;  // its rest temperature (K)
uniform float cmb_log_scale;    // ln of the scale of absolute radiance (2^EV, or 1/panorama_radiance)
uniform float cmb_apex_scale;   // θ_e of the CMB's radiance about the apex, radians (render/apex.py; 0: none)
uniform float cmb_apex_reach;   // θ_R: pixels farther from the apex take one sample
uniform bool shift;             // the effects shift colour (the CMB seen at T/D)
uniform bool present;           // the last pass: tone map and encode the composite in `accum`
uniform sampler2D accum;        // the linear composite (panorama, CMB and stars), origin-padded

// --- panorama: terrell's mip pyramid (RGB16F, S repeat, T clamp, trilinear) ---------------------
uniform sampler2D panorama;
uniform vec2 level0_size;       // (widths[0], heights[0])
uniform float top_level;        // index of the last uploaded level
// (A tiled panorama's uniforms follow terrell's constants, whose sizes they read: below.)

// --- colour tables (colour/dominant_wavelength.py kernel_tables, colour/shift_tables.py ColourShift) ---
// Every table is a 2D texture holding the flat array in row-major order, TABLE_WIDTH texels a row.
uniform sampler2D locus_psi;        // R32F (N,)
uniform isampler2D bin_start;       // R32I (K,)
uniform sampler2D segment_inverse;  // RGB32F (N−1, 3, 3): texel 3·i + row
uniform sampler2D cmf_nodes;        // RGB32F (471, 3): the CMFs at the 1 nm nodes
uniform sampler2D cmf_rgb;          // RGB32F (471, 3): the same as linear sRGB
uniform sampler2D cumulative;       // RGB32F (471, 3): their integrals from 360 nm
uniform mat3 to_xyz;                // (GLSL matrices are column-major: to_xyz[c][r] = array[r, c])
uniform mat3 to_rgb;
uniform mat3 purple_inverse;
uniform mat3 block_inverse;     // B⁻¹: a colour's XYZ → its three block heights (near grey)
uniform float params[15];
uniform int locus_count;            // locus_psi.shape[0]
uniform int bin_count;              // bin_start.shape[0]
uniform sampler2D matrices;         // RGB32F (n_D, 3, 3): texel 3·k + row
uniform int matrix_count;           // n_D
uniform sampler2D chroma;           // RGB32F (n_D, 3, R, R, 3), node-major: texel ((k·3 + i)·R + a)·R + b
uniform int chroma_res;             // R
uniform int chroma_count;           // n_D
uniform vec2 table_params;          // [ln D of the first node, 1/step]

out vec4 fragColor;

// LUMA (the Rec.709 luminance weights), FIRST_NM, LAST_NM (the CMF table's range), the sRGB curve's
// SRGB_* and the ACES fit's ACES_*, and the codes SAMPLING_*, TONEMAP_*, COLOUR_* and PROJECTION_* are
// terrell's constants (terrell.constants, terrell.options, terrell.colour.transfer and
// terrell.render.loop, sent in options.js): renderer.js declares them in place of this line:
// TERRELL_CONSTANTS
// TERRELL_INCLUDE common.glsl
// TERRELL_INCLUDE blackbody.glsl

// --- a tiled panorama (static/tiles.js): its finer levels as tiles in an atlas, `panorama` its base ---
// The base (level tile_levels of the chain, and its mips) is always loaded; the levels finer than it
// are tiles with a border of TILE_BORDER texels in the slots of `atlas`, found through `page_table`:
// level l's tile (x, y) at texel (x, page_row[l] + y), holding slot·PAGE_LEVEL_CODES + the level of
// the finest resident tile over it (its own or an ancestor's), or −1 where only the base is.
uniform bool tiled;
uniform sampler2D atlas;
uniform highp isampler2D page_table;
uniform int tile_levels;                    // tiled levels (0 … tile_levels − 1); the base is level tile_levels
uniform vec4 tile_level[TILE_MAX_LEVELS];   // each tiled level's (width, height, tile width, tile height)
uniform int page_row[TILE_MAX_LEVELS];      // each tiled level's first row in the page table
uniform vec2 slot_size;                     // a slot's texels (the largest tile and its border)
uniform int atlas_columns;                  // slots per row of the atlas
uniform vec2 atlas_size;                    // the atlas's texels

const float MIN_COS_LATITUDE = 1e-9;
// Fisheye rays are differentiated by a central difference (camera_ray_differential_scalar). The CPU
// steps 1e-3 px in float64; in float32 that step would be rounded to ~6 % near x = 1000, so the GPU
// steps 1/16 px (exact in binary): the rays are smooth, the O(h²) error is far below float32 noise.
const float FISHEYE_DIFFERENCE_STEP = 0.0625;
// Tone mappers saturate long before this; in float32 1e30 would overflow their squares (CPU: 1e30).
const float TONEMAP_INPUT_LIMIT = 1e18;

// --- projections/camera.py --------------------------------------------------------------------

// Camera-space unit ray through image point (x, y) (y down) of a camera with intrinsics
// k = (f_x, f_y, p_x, p_y); .w = 1 if the camera sees anything.
vec4 camera_ray_scalar(int code, float x, float y, float width, float height, vec4 k) {
    if (code == PROJECTION_EQUIRECT) {
        return vec4(equirect_to_direction_scalar(x, y, width, height), 1.0);
    }
    float f = k.x;
    // From the principal point; image rows run downwards.
    float cx = x - k.z;
    float cy = k.w - y;
    if (code == PROJECTION_PERSPECTIVE) {
        // q = (cx, cy·f_x/f_y, f_x): an off-axis frustum's pixels need not be square.
        cy *= f / k.y;
        float inv = 1.0 / sqrt(cx * cx + cy * cy + f * f);
        return vec4(cx * inv, cy * inv, f * inv, 1.0);
    }
    float r = sqrt(cx * cx + cy * cy);
    float alpha;
    if (code == PROJECTION_FISHEYE_EQUIDISTANT) {
        alpha = r / f;
    } else {
        float s = r / (2.0 * f);
        if (s > 1.0) return vec4(0.0, 0.0, 1.0, 0.0);
        alpha = 2.0 * asin(s);
    }
    if (alpha > PI) return vec4(0.0, 0.0, 1.0, 0.0);
    if (r == 0.0) return vec4(0.0, 0.0, 1.0, 1.0);
    float s_alpha = sin(alpha) / r;
    return vec4(cx * s_alpha, cy * s_alpha, cos(alpha), 1.0);
}

vec3 one_axis_difference(int code, float x, float y, float width, float height, vec4 k, float hx, float hy, vec3 r) {
    // Central difference; one-sided where a neighbour falls outside the image circle.
    vec4 fp = camera_ray_scalar(code, x + hx, y + hy, width, height, k);
    vec4 gp = camera_ray_scalar(code, x - hx, y - hy, width, height, k);
    float span = 2.0 * (hx + hy);
    vec3 a = fp.xyz;
    vec3 b = gp.xyz;
    if (fp.w == 0.0) { a = r; span -= hx + hy; }
    if (gp.w == 0.0) { b = r; span -= hx + hy; }
    if (span <= 0.0) return vec3(0.0);
    return (a - b) / span;
}

// The ray (returned), whether it sees anything (ok), and its derivatives a = ∂r/∂x, b = ∂r/∂y.
vec3 camera_ray_differential_scalar(int code, float x, float y, float width, float height, vec4 k,
                                    out bool ok, out vec3 a, out vec3 b) {
    ok = true;
    if (code == PROJECTION_PERSPECTIVE) {
        float f = k.x;
        float y_scale = f / k.y;
        float cx = x - k.z;
        float cy = (k.w - y) * y_scale;
        float inv = 1.0 / sqrt(cx * cx + cy * cy + f * f);
        vec3 r = vec3(cx, cy, f) * inv;
        // r = q/|q|, q = (cx, cy, f_x): ∂r = (∂q − r (r·∂q))/|q|, ∂q/∂x = (1, 0, 0), ∂q/∂y = (0, −f_x/f_y, 0).
        a = vec3(1.0 - r.x * r.x, -r.y * r.x, -r.z * r.x) * inv;
        b = vec3(r.x * r.y, r.y * r.y - 1.0, r.z * r.y) * (y_scale * inv);
        return r;
    }
    if (code == PROJECTION_EQUIRECT) {
        float longitude = 2.0 * PI * x / width - PI;
        float latitude = 0.5 * PI - PI * y / height;
        float cos_lat = cos(latitude), sin_lat = sin(latitude);
        float cos_lon = cos(longitude), sin_lon = sin(longitude);
        float s_lon = 2.0 * PI / width;
        float s_lat = -PI / height;
        a = vec3(s_lon * cos_lat * cos_lon, 0.0, -s_lon * cos_lat * sin_lon);
        b = vec3(-s_lat * sin_lat * sin_lon, s_lat * cos_lat, -s_lat * sin_lat * cos_lon);
        return vec3(cos_lat * sin_lon, sin_lat, cos_lat * cos_lon);
    }
    vec4 r = camera_ray_scalar(code, x, y, width, height, k);
    ok = r.w != 0.0;
    float h = FISHEYE_DIFFERENCE_STEP;
    a = one_axis_difference(code, x, y, width, height, k, h, 0.0, r.xyz);
    b = one_axis_difference(code, x, y, width, height, k, 0.0, h, r.xyz);
    return r.xyz;
}

// --- physics/kernels.py -----------------------------------------------------------------------

vec3 rest_direction_differential_scalar(vec3 d, vec3 r, vec3 e, vec3 n, float b, float omb, float g) {
    float u = one_minus_cos(d, n);
    float c = 1.0 - u;
    float q = omb + b * u;
    float ne = dot(n, e);
    float inv = 1.0 / (g * q);
    return (e - ne * n) * inv + (b * ne * inv / q) * (d - c * n) + (ne * inv * inv) * n;
}

// --- render/loop.py _texel_derivative, sampling/kernels.py ---------------------------------

vec2 texel_derivative(vec3 d, vec3 e, float cos_latitude, float width0, float height0) {
    float du = width0 / (2.0 * PI) * (d.z * e.x - d.x * e.z) / (cos_latitude * cos_latitude);
    float dv = -height0 / PI * e.y / cos_latitude;
    return vec2(du, dv);
}

float footprint_length(vec2 duv, float cos_latitude) {
    float su = duv.x * cos_latitude;
    return sqrt(su * su + duv.y * duv.y);
}

// --- tiled panoramas: bilinear and trilinear lookups through the page table --------------------

const int PAGE_LEVEL_CODES = 32;

// Level-0 texel coordinates → texel coordinates of a level of `level_size`, round the seam and over
// the poles (a row above the top is the row as far below it, half a turn round: _tap_index).
vec2 level_position(vec2 uv0, vec2 level_size) {
    vec2 p = uv0 * (level_size / level0_size);
    if (p.y < 0.0) {
        p = vec2(p.x + 0.5 * level_size.x, -p.y);
    } else if (p.y > level_size.y) {
        p = vec2(p.x + 0.5 * level_size.x, 2.0 * level_size.y - p.y);
    }
    p.x -= level_size.x * floor(p.x / level_size.x);
    return p;
}

// The tile of a tiled level under texel position p.
ivec2 tile_of(vec2 p, vec4 info) {
    vec2 last = ceil(info.xy / info.zw) - 1.0;
    return ivec2(clamp(floor(p / info.zw), vec2(0.0), last));
}

// A bilinear lookup of tiled level `level` at level-0 texel coordinates uv0: its tile where resident,
// else the finest resident tile over it (the page table says which), else the base's level 0.
vec3 tiled_bilinear(vec2 uv0, int level) {
    vec4 info = tile_level[level];
    vec2 p = level_position(uv0, info.xy);
    ivec2 t = tile_of(p, info);
    int entry = texelFetch(page_table, ivec2(t.x, page_row[level] + t.y), 0).r;
    if (entry < 0) return textureLod(panorama, uv0 / level0_size, 0.0).rgb;
    int slot = entry / PAGE_LEVEL_CODES;
    int resident = entry - slot * PAGE_LEVEL_CODES;
    if (resident != level) {
        info = tile_level[resident];
        p = level_position(uv0, info.xy);
        t = tile_of(p, info);
    }
    // Within the tile (cut at the level's right and bottom edges); its border holds the taps beyond.
    vec2 origin = vec2(t) * info.zw;
    vec2 q = clamp(p - origin, vec2(0.0), min(info.zw, info.xy - origin));
    vec2 corner = vec2(float(slot - atlas_columns * (slot / atlas_columns)), float(slot / atlas_columns)) * slot_size;
    return textureLod(atlas, (corner + float(TILE_BORDER) + q) / atlas_size, 0.0).rgb;
}

// The trilinear lookup of a tiled panorama: the two levels around lod blended (as the hardware blends
// the mips of one texture), tiled levels through the atlas, the base and coarser from `panorama`.
vec3 tiled_trilinear(vec2 uv0, float lod) {
    float base = float(tile_levels);
    lod = clamp(lod, 0.0, top_level);
    if (lod >= base) return textureLod(panorama, uv0 / level0_size, lod - base).rgb;
    int level = int(floor(lod));
    float t = lod - float(level);
    vec3 a = tiled_bilinear(uv0, level);
    if (t == 0.0) return a;
    vec3 b = level + 1 < tile_levels ? tiled_bilinear(uv0, level + 1) : textureLod(panorama, uv0 / level0_size, 0.0).rgb;
    return a + t * (b - a);
}

// A trilinear lookup at level-0 texel coordinates (u0, v0) and level lod (the hardware blends the
// two levels around lod, as _trilinear does; lod ≤ 0 is level 0 bilinear, lod ≥ top the top level).
vec3 sample_trilinear(vec2 uv0, float lod) {
    if (tiled) return tiled_trilinear(uv0, lod);
    return textureLod(panorama, uv0 / level0_size, clamp(lod, 0.0, top_level)).rgb;
}

vec3 sample_anisotropic(vec2 uv0, vec2 dx, vec2 dy, float cos_latitude) {
    float px = footprint_length(dx, cos_latitude);
    float py = footprint_length(dy, cos_latitude);
    float p_max, p_min;
    vec2 axis;
    if (px >= py) { p_max = px; p_min = py; axis = dx; } else { p_max = py; p_min = px; axis = dy; }
    // Taps never need to go round a ring more than once.
    axis.x = clamp(axis.x, -level0_size.x, level0_size.x);
    if (p_max <= 1.0) return sample_trilinear(uv0, 0.0);
    p_min = max(p_min, 1e-12);
    int n = int(min(ceil(p_max / p_min), float(max_aniso)));
    n = max(n, 1);
    float lod = log2(p_max / float(n));
    vec3 sum = vec3(0.0);
    for (int k = 0; k < 64; ++k) {
        if (k >= n) break;
        float t = (float(k) + 0.5) / float(n) - 0.5;
        sum += sample_trilinear(uv0 + t * axis, lod);
    }
    return sum / float(n);
}

// --- sampling/kernels.py: the magnification filters (bicubic, lanczos) ---------------------------
// Where the footprint's longer axis is at most a texel, Catmull–Rom (Keys, a = CUBIC_A, 4×4 texels)
// or Lanczos-3 (6×6, each axis's weights normalised to sum 1) at level 0, read texel by texel
// (texelFetch: no hardware filtering), addressed as the CPU addresses a panorama (_tap_index).

const float CUBIC_A = -0.5;
const float LANCZOS_LOBES = 3.0;
const float HALF_SQRT3 = 0.8660254037844386;

// Texel (i, j) of level 0, round the seam and over the poles as often as it takes: row j is row
// j mod 2H, and rows H … 2H − 1 of that are reflected, half a revolution round (no % on negative ints:
// it is undefined in GLSL ES).
vec3 wrapped_texel(int i, int j) {
    int width = int(level0_size.x);
    int height = int(level0_size.y);
    int period = 2 * height;
    j -= period * int(floor(float(j) / float(period)));
    if (j >= height) {
        j = period - 1 - j;
        i += width / 2;
    }
    i -= width * int(floor(float(i) / float(width)));
    // A tiled panorama's level-0 texel: a bilinear lookup at its centre (the texel itself, or where its
    // tile has not arrived, its ancestors' value there).
    if (tiled) return tiled_bilinear(vec2(float(i), float(j)) + 0.5, 0);
    return texelFetch(panorama, ivec2(i, j), 0).rgb;
}

// _cubic_weights: Keys' W(t) at t = f + 1, f, 1 − f, 2 − f for the texels i0 − 1 … i0 + 2.
void cubic_weights(float f, out float w[6]) {
    float a = CUBIC_A;
    float t0 = f + 1.0, g = 1.0 - f, t3 = 2.0 - f;
    w[0] = (((t0 - 5.0) * t0 + 8.0) * t0 - 4.0) * a;
    w[1] = ((a + 2.0) * f - (a + 3.0)) * f * f + 1.0;
    w[2] = ((a + 2.0) * g - (a + 3.0)) * g * g + 1.0;
    w[3] = (((t3 - 5.0) * t3 + 8.0) * t3 - 4.0) * a;
    w[4] = 0.0;
    w[5] = 0.0;
}

// _lanczos_weights: sinc(t)·sinc(t/3) at t = f − m for the texels i0 + m, m = −2 … 3, normalised; with
// s = sin(πf/3), c = cos(πf/3), sin(πt/3) = s cos(mπ/3) − c sin(mπ/3), and the common factor
// 3 sin(πf)/π² cancelled by the normalisation.
void lanczos_weights(float f, out float w[6]) {
    if (f == 0.0) {
        w[0] = 0.0; w[1] = 0.0; w[2] = 1.0; w[3] = 0.0; w[4] = 0.0; w[5] = 0.0;
        return;
    }
    float s = sin(f * (PI / LANCZOS_LOBES));
    float c = sqrt(1.0 - s * s);
    float hs = 0.5 * s, hc = HALF_SQRT3 * c;
    float t0 = f + 2.0, t1 = f + 1.0, t3 = f - 1.0, t4 = f - 2.0, t5 = f - 3.0;
    w[0] = (hc - hs) / (t0 * t0);
    w[1] = -(hs + hc) / (t1 * t1);
    w[2] = s / (f * f);
    w[3] = (hc - hs) / (t3 * t3);
    w[4] = -(hs + hc) / (t4 * t4);
    w[5] = s / (t5 * t5);
    float inv = 1.0 / (w[0] + w[1] + w[2] + w[3] + w[4] + w[5]);
    for (int m = 0; m < 6; ++m) w[m] *= inv;
}

// _separable_level at level 0: the weights times the 4×4 or 6×6 texels around uv0 (centres at +0.5),
// clamped at 0.
vec3 sample_separable(vec2 uv0, bool lanczos) {
    vec2 xy = uv0 - 0.5;
    vec2 cell = floor(xy);
    vec2 f = xy - cell;
    float wx[6], wy[6];
    int taps, first;
    if (lanczos) {
        lanczos_weights(f.x, wx);
        lanczos_weights(f.y, wy);
        taps = 6;
        first = -2;
    } else {
        cubic_weights(f.x, wx);
        cubic_weights(f.y, wy);
        taps = 4;
        first = -1;
    }
    ivec2 i0 = ivec2(cell) + first;
    vec3 sum = vec3(0.0);
    for (int n = 0; n < 6; ++n) {
        if (n >= taps) break;
        vec3 row = vec3(0.0);
        for (int m = 0; m < 6; ++m) {
            if (m >= taps) break;
            row += wx[m] * wrapped_texel(i0.x + m, i0.y + n);
        }
        sum += wy[n] * row;
    }
    return max(sum, 0.0);  // _NO_UNDERSHOOT: the negative lobes never take a value below 0
}

// One sample at image point (x, y): filtered object-frame radiance, its Doppler factor, whether seen.
vec3 sample_view(float x, float y, float spacing, out float doppler, out bool ok) {
    vec3 a, b;
    vec3 c = camera_ray_differential_scalar(projection_code, x, y, size.x, size.y, camera, ok, a, b);
    doppler = 1.0;
    if (!ok) return vec3(0.0);
    vec3 o = rot * c;
    // Observer frame → object frame: aberration.
    vec3 d = rest_direction_scalar(o, heading, speed, one_minus_speed, gamma);
    doppler = doppler_factor_scalar(o, heading, speed, one_minus_speed, gamma);
    float width0 = level0_size.x;
    float height0 = level0_size.y;
    vec2 uv0 = direction_to_equirect_scalar(d, width0, height0);
    if (sampling_code == SAMPLING_BILINEAR) return sample_trilinear(uv0, 0.0);
    // The footprint carried through the orientation and the exact Jacobian of the aberration.
    a = rest_direction_differential_scalar(o, d, rot * (a * spacing), heading, speed, one_minus_speed, gamma);
    b = rest_direction_differential_scalar(o, d, rot * (b * spacing), heading, speed, one_minus_speed, gamma);
    float cos_latitude = max(sqrt(d.x * d.x + d.z * d.z), MIN_COS_LATITUDE);
    vec2 dx = texel_derivative(d, a, cos_latitude, width0, height0);
    vec2 dy = texel_derivative(d, b, cos_latitude, width0, height0);
    if (sampling_code == SAMPLING_TRILINEAR) {
        float p = max(footprint_length(dx, cos_latitude), footprint_length(dy, cos_latitude));
        return sample_trilinear(uv0, p > 1.0 ? log2(p) : 0.0);
    }
    if (sampling_code == SAMPLING_BICUBIC || sampling_code == SAMPLING_LANCZOS) {
        // Magnified (P_max ≤ 1): the sharper kernel, where anisotropic makes one bilinear lookup;
        // anisotropic otherwise (sampling/kernels.py anisotropic_magnified_taps).
        float p_max = max(footprint_length(dx, cos_latitude), footprint_length(dy, cos_latitude));
        if (p_max <= 1.0) return sample_separable(uv0, sampling_code == SAMPLING_LANCZOS);
    }
    if (sampling_code == SAMPLING_GPU && !tiled) {
        // The GPU's own anisotropic filter, fed the analytic gradients (no seam discontinuity).
        return textureGrad(panorama, uv0 / level0_size, dx / level0_size, dy / level0_size).rgb;
    }
    return sample_anisotropic(uv0, dx, dy, cos_latitude);
}

// --- colour/kernels.py ------------------------------------------------------------------------

// The spike's colour: the CMFs' sRGB at the wavelength.
vec3 cmf_scalar(float wavelength) {
    if (!(wavelength >= FIRST_NM && wavelength <= LAST_NM)) return vec3(0.0);
    float offset = wavelength - FIRST_NM;
    int i = min(int(offset), 469);
    float t = offset - float(i);
    vec3 n0 = fetch3(cmf_rgb, i);
    vec3 n1 = fetch3(cmf_rgb, i + 1);
    return n0 + t * (n1 - n0);
}

vec3 cumulative_cmf_scalar(float wavelength) {
    if (!(wavelength > FIRST_NM)) return vec3(0.0);
    if (wavelength >= LAST_NM) return fetch3(cumulative, 470);
    float offset = wavelength - FIRST_NM;
    int i = min(int(offset), 469);
    float t = offset - float(i);
    float h = 0.5 * t * t;
    vec3 n0 = fetch3(cmf_nodes, i);
    vec3 n1 = fetch3(cmf_nodes, i + 1);
    return fetch3(cumulative, i) + t * n0 + h * (n1 - n0);
}

float pseudo_angle_scalar(float dx, float dy) {
    if (dy >= 0.0) {
        if (dx >= 0.0) return dx + dy > 0.0 ? dy / (dx + dy) : 0.0;
        return 1.0 - dx / (dy - dx);
    }
    if (dx < 0.0) return 2.0 - dy / (-dx - dy);
    return 3.0 + dx / (dx - dy);
}

vec3 dominant_wavelength_shift_scalar(vec3 rgb, float doppler) {
    // rgb → XYZ against the flat spectrum's white, in spectral units.
    vec3 xyz = to_xyz * rgb;
    float x = xyz.x, y = xyz.y, z = xyz.z;
    float total = x + y + z;
    if (!(total > 0.0)) return vec3(0.0);
    vec3 flat_xyz = vec3(params[5], params[6], params[7]);
    vec3 n = cross(xyz, flat_xyz);
    float norm2 = dot(n, n);
    float ff = dot(flat_xyz, flat_xyz);
    float weight = 0.0, lam = 0.0, weight2 = 0.0, lam2 = 0.0;
    float flat_part;
    if (norm2 <= 1e-24 * dot(xyz, xyz) * ff) {
        flat_part = dot(xyz, flat_xyz) / ff;  // grey: all flat part
    } else {
        float psi = params[2] - pseudo_angle_scalar(x - params[0] * total, y - params[1] * total);
        if (psi < 0.0) psi += 4.0;
        int last = locus_count - 1;
        if (psi > fetch1(locus_psi, last)) {
            // Purple: two spikes at the ends of the line of purples, plus the flat part.
            vec3 w = purple_inverse * xyz;
            weight = max(w.x, 0.0);
            weight2 = max(w.y, 0.0);
            flat_part = max(w.z, 0.0);
            lam = params[8];
            lam2 = params[9];
        } else {
            int lo = texelFetch(bin_start, table_texel(min(int(psi * params[10]), bin_count - 1)), 0).r;
            for (int step = 0; step < 1024; ++step) {
                if (!(lo < last - 1 && fetch1(locus_psi, lo + 1) <= psi)) break;
                lo += 1;
            }
            vec3 m0 = fetch3(segment_inverse, 3 * lo);
            vec3 m1 = fetch3(segment_inverse, 3 * lo + 1);
            vec3 m2 = fetch3(segment_inverse, 3 * lo + 2);
            float alpha = dot(m0, xyz);
            float beta_w = dot(m1, xyz);
            flat_part = max(dot(m2, xyz), 0.0);
            weight = alpha + beta_w;
            float t;
            if (weight > 0.0) {
                t = clamp(beta_w / weight, 0.0, 1.0);
            } else {
                weight = 0.0;
                t = 0.0;
            }
            lam = params[8] + float(lo) + t;
        }
    }
    // Near grey the spikes give way to the block metamer (colour/kernels.py _near_grey_blocks): the
    // share t from the purity p, the blocks' heights h_k = (1 − t)·w + t·b_k with b = B⁻¹·XYZ.
    float purity = 1.0 - flat_part * (params[5] + params[6] + params[7]) / total;
    vec3 heights = vec3(flat_part);
    if (purity < params[14]) {
        float u = clamp((purity - params[13]) / (params[14] - params[13]), 0.0, 1.0);
        float share = 1.0 - u * u * (3.0 - 2.0 * u);
        weight *= 1.0 - share;
        weight2 *= 1.0 - share;
        heights = (1.0 - share) * flat_part + share * (block_inverse * xyz);
    }
    // The shift: spikes move to Dλ, the blocks' edges to D·e_k at heights h_k/D.
    vec3 o = weight * cmf_scalar(doppler * lam);
    if (weight2 > 0.0) o += weight2 * cmf_scalar(doppler * lam2);
    if (heights.x > 0.0 || heights.y > 0.0 || heights.z > 0.0) {
        vec3 band = heights.z * cumulative_cmf_scalar(doppler * params[4]) - heights.x * cumulative_cmf_scalar(doppler * params[3]);
        if (heights.x != heights.y || heights.y != heights.z) {
            band += (heights.x - heights.y) * cumulative_cmf_scalar(doppler * params[11])
                  + (heights.y - heights.z) * cumulative_cmf_scalar(doppler * params[12]);
        }
        o += to_rgb * (band / doppler);
    }
    return o;
}

// Position on the uniform ln D grid, clamped to the table: (k, t).
vec2 log_index(float doppler, int count) {
    float position = (log(doppler) - table_params.x) * table_params.y;
    if (!(position > 0.0)) return vec2(0.0, 0.0);
    if (position >= float(count - 1)) return vec2(float(count - 2), 1.0);
    float k = floor(position);
    return vec2(k, position - k);
}

vec3 matrix_shift_scalar(vec3 rgb, float doppler) {
    vec2 kt = log_index(doppler, matrix_count);
    int k = int(kt.x);
    float t = kt.y;
    float s = 1.0 - t;
    // Texel 3k + row holds row `row` of M_k.
    vec3 r0 = s * fetch3(matrices, 3 * k) + t * fetch3(matrices, 3 * k + 3);
    vec3 r1 = s * fetch3(matrices, 3 * k + 1) + t * fetch3(matrices, 3 * k + 4);
    vec3 r2 = s * fetch3(matrices, 3 * k + 2) + t * fetch3(matrices, 3 * k + 5);
    return vec3(dot(r0, rgb), dot(r1, rgb), dot(r2, rgb));
}

vec3 chroma_table_shift_scalar(vec3 rgb, float doppler) {
    float r = max(rgb.r, 0.0), g = max(rgb.g, 0.0), b = max(rgb.b, 0.0);
    int i;
    float m, p, q;
    if (r >= g && r >= b) { i = 0; m = r; p = g; q = b; }
    else if (g >= b) { i = 1; m = g; p = b; q = r; }
    else { i = 2; m = b; p = r; q = g; }
    if (!(m > 0.0)) return vec3(0.0);
    int res = chroma_res;
    float pa = p / m * float(res - 1);
    float pb = q / m * float(res - 1);
    int ia = min(int(pa), res - 2);
    int ib = min(int(pb), res - 2);
    float ta = pa - float(ia);
    float tb = pb - float(ib);
    vec2 kt = log_index(doppler, chroma_count);
    int k = int(kt.x);
    float td = kt.y;
    // The site's chroma table is node-major (its files hold a few ln D nodes each), so node k + 1 of
    // a corner is one node's texels, 3·R·R, further on (the CPU's is (3, R, R, n_D, 3)).
    int node = 3 * res * res;
    vec3 sum = vec3(0.0);
    for (int da = 0; da < 2; ++da) {
        float wa = da == 1 ? ta : 1.0 - ta;
        for (int db = 0; db < 2; ++db) {
            float wab = wa * (db == 1 ? tb : 1.0 - tb);
            int base = ((k * 3 + i) * res + ia + da) * res + ib + db;
            sum += wab * ((1.0 - td) * fetch3(chroma, base) + td * fetch3(chroma, base + node));
        }
    }
    return m * sum;
}

// --- colour/shift_stage.py --------------------------------------------------------------------

vec3 shift_colour_scalar(vec3 rgb, float doppler, int code) {
    if (code == COLOUR_DOMINANT_WAVELENGTH) return dominant_wavelength_shift_scalar(rgb, doppler);
    if (code == COLOUR_MATRIX) return matrix_shift_scalar(rgb, doppler);
    if (code == COLOUR_CHROMA_TABLE) return chroma_table_shift_scalar(rgb, doppler);
    return rgb;
}

// --- render/loop.py _tonemap ----------------------------------------------------------------

// The fit's rational curve (v(v + a) − b) / (v(c·v + d) + e), with a … e = ACES_CURVE.
float aces_curve(float v) {
    return (v * (v + ACES_CURVE[0]) - ACES_CURVE[1]) / (v * (ACES_CURVE[2] * v + ACES_CURVE[3]) + ACES_CURVE[4]);
}

vec3 tonemap(vec3 c, int code) {
    if (code != TONEMAP_CLIP) c = min(c, vec3(TONEMAP_INPUT_LIMIT));
    if (code == TONEMAP_ACES) {
        // S. Hill's ACES fit (BakingLab, MIT licence): the rows of render/loop.py ACES_INPUT, ACES_OUTPUT.
        vec3 a = vec3(
            aces_curve(dot(ACES_INPUT[0], c)),
            aces_curve(dot(ACES_INPUT[1], c)),
            aces_curve(dot(ACES_INPUT[2], c)));
        return clamp(vec3(
            dot(ACES_OUTPUT[0], a),
            dot(ACES_OUTPUT[1], a),
            dot(ACES_OUTPUT[2], a)), 0.0, 1.0);
    }
    if (code == TONEMAP_REINHARD) {
        float luminance = dot(LUMA, c);
        if (luminance > 0.0) c *= 1.0 / (1.0 + luminance);
    }
    return c;
}

// 8-bit sRGB code (IEC 61966-2-1 curve, rounded to nearest), as colour/transfer.py srgb8_encode_scalar.
float srgb8_encode(float v) {
    if (!(v > 0.0)) return 0.0;
    if (v >= 1.0) return 255.0;
    float e = v <= SRGB_LINEAR_KNEE ? SRGB_SLOPE * v : SRGB_SCALE * pow(v, 1.0 / SRGB_EXPONENT) - SRGB_OFFSET;
    return floor(255.0 * e + 0.5);
}

// The CMB through the image point with Doppler factor D: an isotropic blackbody, so exactly a
// blackbody at T/D (D⁴·rgb(T/D) times the effects' radiance power), always gamut-mapped
// (sampling/spectral.py TemperaturePanorama).
vec3 cmb_radiance(float doppler) {
    float log_scale = cmb_log_scale + radiance_power * log(doppler);
    return gamut_map_scalar(planck_shift_scalar(cmb_temperature, doppler, shift, keep_luminance, log_scale));
}

// The angle between unit vectors, accurate at any size (render/loop.py _angle).
float angle_between(vec3 a, vec3 b) {
    return atan(length(cross(a, b)), dot(a, b));
}

// The CMB over the pixel centred on (x, y), whose centre sees D = `doppler`: that one sample, or, where
// the pixel may see within cmb_apex_reach of the apex, the mean of samples spaced cmb_apex_scale /
// APEX_SAMPLES_PER_SCALE apart, at most MAX_APEX_SUPERSAMPLE a side (render/apex.py; the CPU counts a
// whole 16-pixel tile's samples the same way, render/loop.py _apex_samples): at high rapidity the
// CMB's light gathers into a spot smaller than a pixel there.
vec3 cmb_pixel(float x, float y, float doppler) {
    vec3 centre = cmb_radiance(doppler);
    if (cmb_apex_scale <= 0.0) return centre;
    vec4 c = camera_ray_scalar(projection_code, x, y, size.x, size.y, camera);
    // The pixel's angular radius about its centre: its widest corner.
    float spread = 0.0;
    for (int k = 0; k < 4; k++) {
        vec4 r = camera_ray_scalar(projection_code, x + (k % 2 == 0 ? -0.5 : 0.5), y + (k < 2 ? -0.5 : 0.5), size.x, size.y, camera);
        if (r.w != 0.0) spread = max(spread, angle_between(c.xyz, r.xyz));
    }
    if (angle_between(rot * c.xyz, heading) - spread > cmb_apex_reach) return centre;
    // The pixel's angle: its diagonal's share of twice its radius.
    float needed = ceil(APEX_SAMPLES_PER_SCALE * sqrt(2.0) * spread / cmb_apex_scale);
    int n = int(clamp(needed, 1.0, float(MAX_APEX_SUPERSAMPLE)));
    if (n == 1) return centre;
    vec3 sum = vec3(0.0);
    float step = 1.0 / float(n);
    for (int j = 0; j < n; j++) {
        for (int i = 0; i < n; i++) {
            vec4 r = camera_ray_scalar(projection_code, x - 0.5 + (float(i) + 0.5) * step, y - 0.5 + (float(j) + 0.5) * step,
                                       size.x, size.y, camera);
            if (r.w == 0.0) continue;
            sum += cmb_radiance(doppler_factor_scalar(rot * r.xyz, heading, speed, one_minus_speed, gamma));
        }
    }
    return sum * (step * step);
}

void main() {
    if (present) {
        // The composite's last pass: exposure is in it already.
        vec3 c = texelFetch(accum, ivec2(gl_FragCoord.xy + origin), 0).rgb;
        c = tonemap(c, tonemap_code);
        fragColor = vec4(srgb8_encode(c.r), srgb8_encode(c.g), srgb8_encode(c.b), 255.0) / 255.0;
        return;
    }
    // Image point of this pixel's centre, rows downwards (gl_FragCoord counts rows upwards).
    float x = gl_FragCoord.x - origin.x;
    float y = size.y - (gl_FragCoord.y - origin.y);
    float doppler;
    bool ok;
    vec3 s = sample_view(x, y, 1.0, doppler, ok);
    if (!ok) {
        fragColor = encode ? vec4(0.0, 0.0, 0.0, 1.0) : vec4(0.0);
        return;
    }
    if (colour_code != COLOUR_NONE) {
        float rest_luminance = dot(LUMA, s);
        // Doppler shift of the reconstructed spectrum (times D⁴: no searchlight yet).
        s = shift_colour_scalar(s, doppler, colour_code);
        if (keep_luminance) {
            float seen = dot(LUMA, s);
            s *= seen > 0.0 ? rest_luminance / seen : 0.0;
        }
    }
    if (radiance_power != 0.0) {
        // Searchlight: L' = D^power L (power −4 for wavelength-integrated radiance).
        s *= pow(doppler, radiance_power);
    }
    if (gamut) s = gamut_map_scalar(s);
    s *= exposure_scale;
    if (cmb) s += cmb_pixel(x, y, doppler);
    if (!encode) {
        fragColor = vec4(s, 1.0);
        return;
    }
    s = tonemap(s, tonemap_code);
    fragColor = vec4(srgb8_encode(s.r), srgb8_encode(s.g), srgb8_encode(s.b), 255.0) / 255.0;
}
