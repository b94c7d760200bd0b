// Blackbodies (docs/design.md §4, "Blackbodies"): colour/kernels.py planck_rgb_scalar and
// planck_shift_scalar, reading terrell's Planck table (colour/blackbody.py planck_table), sent by the
// server as float32. renderer.js pastes this file in place of `// TERRELL_INCLUDE blackbody.glsl`,
// after common.glsl.
//
// Worked in logarithms throughout: ln ∫B cmf dλ spans −2216 … 38 over the table, and a star's flux
// factor (its solid angle, ~1e-18 sr, times D powers and the exposure) is added as a logarithm, so
// nothing overflows or underflows float32 before the last exp.

uniform sampler2D planck;     // RGB32F (n, 2, 3): texel 2k = ln ∫B cmf dλ (X, Y, Z) at T_k, 2k + 1 its d/d ln T
uniform int planck_count;     // n
uniform vec3 planck_grid;     // (ln T₀, 1/step, step) of T_k = T₀ e^(k·step)
uniform mat3 planck_to_rgb;   // the integrals → linear sRGB (a flat spectrum of 1 is white 1)

// ln of the integrals of B(·, T) against the CMFs by cubic Hermite interpolation over ln T with the
// exact slopes; false (black) below the table (T < 10 K); past it, on along the last slope.
bool planck_log_xyz(float temperature, out vec3 log_xyz) {
    log_xyz = vec3(0.0);
    if (!(temperature > 0.0)) return false;
    float position = (log(temperature) - planck_grid.x) * planck_grid.y;
    if (!(position >= 0.0)) return false;
    int last = planck_count - 1;
    float step = planck_grid.z;
    int k;
    float h00, h10, h01, h11;
    if (position < float(last)) {
        k = int(position);
        float t = position - float(k);
        h00 = (1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t);
        h10 = t * (1.0 - t) * (1.0 - t) * step;
        h01 = t * t * (3.0 - 2.0 * t);
        h11 = t * t * (t - 1.0) * step;
    } else {
        k = last - 1;
        h00 = 0.0; h10 = 0.0; h01 = 1.0; h11 = (position - float(last)) * step;
    }
    log_xyz = h00 * fetch3(planck, 2 * k) + h10 * fetch3(planck, 2 * k + 1)
            + h01 * fetch3(planck, 2 * k + 2) + h11 * fetch3(planck, 2 * k + 3);
    return true;
}

// Linear sRGB of e^log_scale × B(·, T).
vec3 planck_rgb_scalar(float temperature, float log_scale) {
    vec3 log_xyz;
    if (!planck_log_xyz(temperature, log_xyz)) return vec3(0.0);
    return planck_to_rgb * exp(log_xyz + log_scale);
}

// The colour stage of temperature panoramas, times e^log_scale: D⁴·rgb(T/D) (the spectrum seen is
// D⁻⁵ B(λ'/D, T) = B(λ', T/D)), or rgb(T) unshifted; keep_luminance rescales the shifted colour to
// the luminance at rest (effects=doppler).
vec3 planck_shift_scalar(float temperature, float doppler, bool shift, bool keep_luminance, float log_scale) {
    if (!shift) return planck_rgb_scalar(temperature, log_scale);
    vec3 c = planck_rgb_scalar(temperature / doppler, log_scale + 4.0 * log(doppler));
    if (keep_luminance) {
        float rest = dot(LUMA, planck_rgb_scalar(temperature, log_scale));
        float seen = dot(LUMA, c);
        c *= seen > 0.0 ? rest / seen : 0.0;
    }
    return c;
}
