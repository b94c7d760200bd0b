// terrell's shared shader functions: the table layout, the equirect projection, the aberration and
// the gamut map, line-by-line ports of the CPU kernels with their symbols (docs/design.md §1, §3).
// renderer.js pastes this file in place of a shader's `// TERRELL_INCLUDE common.glsl` line, after
// terrell's constants (LUMA, FIRST_NM, LAST_NM).

const float PI = 3.141592653589793;
const int TABLE_WIDTH = 2048;

// Every table is a 2D texture holding the flat array in row-major order, TABLE_WIDTH texels a row.
ivec2 table_texel(int n) { return ivec2(n % TABLE_WIDTH, n / TABLE_WIDTH); }
float fetch1(sampler2D s, int n) { return texelFetch(s, table_texel(n), 0).r; }
vec3 fetch3(sampler2D s, int n) { return texelFetch(s, table_texel(n), 0).rgb; }

// --- projections/equirect.py ------------------------------------------------------------------

vec3 equirect_to_direction_scalar(float x, float y, float width, float height) {
    float longitude = 2.0 * PI * x / width - PI;
    float latitude = 0.5 * PI - PI * y / height;
    float cos_lat = cos(latitude);
    return vec3(cos_lat * sin(longitude), sin(latitude), cos_lat * cos(longitude));
}

vec2 direction_to_equirect_scalar(vec3 d, float width, float height) {
    float longitude = atan(d.x, d.z);
    float latitude = asin(clamp(d.y, -1.0, 1.0));
    return vec2((longitude + PI) * (width / (2.0 * PI)), (0.5 * PI - latitude) * (height / PI));
}

// --- physics/kernels.py -----------------------------------------------------------------------

// The motion as n, β, 1 − β and γ, written so that nothing cancels (docs/design.md §3): with
// u = 1 − n·d' = |d' − n|²/2, 1 − β·d' = (1 − β) + βu.
float one_minus_cos(vec3 d, vec3 n) {
    vec3 e = d - n;
    return 0.5 * dot(e, e);
}

// Object-frame direction of observer-frame direction d (motion n, β = b, 1 − β = omb, γ = g). The
// inverse map, object → observer frame, is the same with n → −n.
vec3 rest_direction_scalar(vec3 d, vec3 n, float b, float omb, float g) {
    float u = one_minus_cos(d, n);
    float c = 1.0 - u;
    float q = omb + b * u;
    return (d - c * n) / (g * q) + ((omb - u) / q) * n;
}

// D = γ(1 − β n·d) of observer-frame direction d.
float doppler_factor_scalar(vec3 d, vec3 n, float b, float omb, float g) {
    return g * (omb + b * one_minus_cos(d, n));
}

// --- colour/kernels.py gamut_map_scalar -------------------------------------------------------

vec3 gamut_map_scalar(vec3 c) {
    float low = min(c.r, min(c.g, c.b));
    if (low >= 0.0) return c;
    float luminance = dot(LUMA, c);
    if (!(luminance > 0.0)) return vec3(0.0);
    float t = luminance / (luminance - low);
    return max(luminance + t * (c - luminance), 0.0);
}
