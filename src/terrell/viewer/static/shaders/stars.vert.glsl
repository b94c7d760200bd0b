#version 300 es
// Stars as exact point sources (docs/design.md §4, "Stars"): a line-by-line port of
// src/terrell/render/stars.py (_splat, _pixel), one star per vertex, drawn as a point sprite that
// covers its 5×5-pixel splat (stars.frag.glsl spreads the flux):
//
//   ICRS direction → world (sky_to_world: the sky frame and its rotation)
//     → observer frame: the aberration's inverse (rest_direction_scalar with −n), D = γ(1 − β·d′)
//     → seen spectral flux F′_λ(λ) = D⁻³ F_λ(λ/D) = D²·Ω·B_λ(λ, T/D) (effects=full): the colour stage
//       of temperature panoramas (planck_shift_scalar) times Ω·D^flux_power, gamut-mapped
//     → the seen V magnitude against the limit → the projection's inverse → the pixel.
//
// In an equirect view a splat that crosses the seam or a pole goes on across it, as on the CPU:
// instances 1–3 of each star are its copies shifted by ±width (seam), reflected over the pole half a
// turn round, and both; a copy that is not needed is moved outside the clip volume.
precision highp float;
precision highp int;
precision highp sampler2D;

in vec3 direction;          // ICRS unit vector (sky/celestial.py icrs_direction)
in float temperature;       // K (sky/photometry.py: Ballesteros 2012 from B − V)
in float log_solid_angle;   // ln Ω (sr): F_λ = Ω·B_λ(λ, T)

uniform mat3 sky_to_world;      // ICRS → the panorama's world (sky/celestial.py sky_to_world)
uniform mat3 rot;               // camera → world
uniform vec3 heading;           // unit direction of the motion
uniform float speed;            // β
uniform float one_minus_speed;  // 1 − β, exact
uniform float gamma;            // γ
uniform int projection_code;    // PROJECTION_PERSPECTIVE, _EQUIRECT, _FISHEYE_EQUIDISTANT, _FISHEYE_EQUISOLID
uniform vec2 size;              // the image (pixels)
uniform float pad;              // pixels of the target round the image (the splat's reach)
uniform vec4 camera;            // intrinsics (f_x, f_y, p_x, p_y), pixels (render.frag.glsl's)
uniform float log_exposure;     // ln of the scale of absolute radiance (2^EV, or 1/panorama_radiance)
uniform float flux_power;       // Ω·D^flux_power on the stage: the radiance power + 2, or 0
uniform bool shift;             // the effects shift colour (T/D)
uniform bool keep_luminance;    // effects=doppler
uniform float magnitude_limit;  // the faintest seen V magnitude drawn (1e30: all)

flat out vec3 flux;             // the star's flux in the image's units (radiance × sr)
flat out vec2 centre;           // this copy's centre (image pixels, rows downwards)
flat out ivec2 first;           // this copy's 5×5 window: first column and row
flat out float inv_total;       // 1 / the Gaussian weights' sum over the window

// TERRELL_CONSTANTS
// TERRELL_INCLUDE common.glsl
// TERRELL_INCLUDE blackbody.glsl
// STAR_PSF_SIGMA_PX and STAR_PSF_RADIUS_PX (the splat, render/stars.py), V_EFFECTIVE_NM and
// LOG_V_ZERO_POINT (sky/photometry.py), RADIATION_C2_NM_K and LOG_RADIATION_C1 (colour/blackbody.py)
// are among terrell's constants above.

// ln B_λ without overflow: ln(2hc²/λ⁵) − ln(eˣ − 1), x = hc/λkT (colour/blackbody.py log_planck_scalar, its constants from OPTIONS.sky).
float log_planck(float wavelength_nm, float temperature_k) {
    float x = RADIATION_C2_NM_K / (wavelength_nm * temperature_k);
    // ln(eˣ − 1) = x + ln(1 − e⁻ˣ) for large x; for small x a series of eˣ − 1 (GLSL has no expm1).
    float log_em1 = x > 1e-2 ? x + log(1.0 - exp(-x)) : log(x * (1.0 + x * (0.5 + x / 6.0)));
    return LOG_RADIATION_C1 - 5.0 * log(wavelength_nm) - log_em1;
}

float gaussian(float offset) {
    return exp(-offset * offset / (2.0 * STAR_PSF_SIGMA_PX * STAR_PSF_SIGMA_PX));
}

// The sum of the Gaussian's weights at pixels first … first + 4 along one axis.
float weight_sum(float c, int first_pixel) {
    float sum = 0.0;
    for (int k = 0; k <= 2 * STAR_PSF_RADIUS_PX; ++k) sum += gaussian(float(first_pixel + k) + 0.5 - c);
    return sum;
}

void cull() {
    gl_Position = vec4(2.0, 2.0, 2.0, 1.0);  // outside the clip volume: nothing drawn
    gl_PointSize = 1.0;
    flux = vec3(0.0);
}

void main() {
    vec3 d = sky_to_world * direction;
    // Object frame → observer frame: the aberration's inverse is the same map with −n.
    vec3 o = rest_direction_scalar(d, -heading, speed, one_minus_speed, gamma);
    float doppler = doppler_factor_scalar(o, heading, speed, one_minus_speed, gamma);
    float log_doppler = log(doppler);
    // The flux factor Ω·D^power on the stage's D⁴·rgb(T/D) (full: D²·Ω·B(λ, T/D)).
    float log_scale = log_solid_angle + flux_power * log_doppler;
    // The magnitude seen: that flux at 545 nm against the V zero point.
    float log_flux = shift && !keep_luminance
        ? log_scale + 4.0 * log_doppler + log_planck(V_EFFECTIVE_NM, temperature / doppler)
        : log_scale + log_planck(V_EFFECTIVE_NM, temperature);
    if (-2.5 * (log_flux - LOG_V_ZERO_POINT) / log(10.0) > magnitude_limit) { cull(); return; }
    // World → camera (the orientation's transpose), then the projection's inverse.
    vec3 c = transpose(rot) * o;
    vec2 p;
    if (projection_code == PROJECTION_EQUIRECT) {
        p = direction_to_equirect_scalar(c, size.x, size.y);
    } else if (projection_code == PROJECTION_PERSPECTIVE) {
        if (c.z <= 0.0) { cull(); return; }
        // The pinhole's inverse: the tangent-plane point times each axis's focal length.
        p = vec2(camera.z + camera.x * c.x / c.z, camera.w - camera.y * c.y / c.z);
    } else {
        float rho = length(c.xy);
        float alpha = atan(rho, c.z);
        float radius = projection_code == PROJECTION_FISHEYE_EQUIDISTANT ? camera.x * alpha : 2.0 * camera.x * sin(0.5 * alpha);
        p = rho > 0.0 ? camera.zw + radius * vec2(c.x, -c.y) / rho : camera.zw;
    }
    float r = float(STAR_PSF_RADIUS_PX);
    if (projection_code != PROJECTION_EQUIRECT && !(p.x >= -r && p.x < size.x + r && p.y >= -r && p.y < size.y + r)) { cull(); return; }
    ivec2 window = ivec2(floor(p)) - STAR_PSF_RADIUS_PX;
    inv_total = 1.0 / (weight_sum(p.x, window.x) * weight_sum(p.y, window.y));
    // This instance's copy (equirect only): 0 the star, 1 across the seam, 2 over the pole, 3 both.
    int copy = gl_InstanceID;
    int width = int(size.x), height = int(size.y);
    if (copy >= 2) {
        // Over a pole: rows reflected (row j → −1 − j, or 2H − 1 − j), half a turn round.
        if (window.y < 0) { p.y = -p.y; window.y = -window.y - 2 * STAR_PSF_RADIUS_PX - 1; }
        else if (window.y + 2 * STAR_PSF_RADIUS_PX >= height) { p.y = 2.0 * size.y - p.y; window.y = 2 * height - window.y - 2 * STAR_PSF_RADIUS_PX - 1; }
        else { cull(); return; }
        p.x += float(width / 2);
        window.x += width / 2;
    }
    if (copy == 1 || copy == 3) {
        // Round the seam.
        int turn = window.x < 0 ? width : (window.x + 2 * STAR_PSF_RADIUS_PX >= width ? -width : 0);
        if (turn == 0) { cull(); return; }
        p.x += float(turn);
        window.x += turn;
    }
    // The stage's colour (hot and cold blackbodies lie outside the sRGB gamut: desaturated at
    // constant luminance) times the flux factor and the exposure.
    flux = gamut_map_scalar(planck_shift_scalar(temperature, doppler, shift, keep_luminance, log_scale + log_exposure));
    centre = p;
    first = window;
    // The point sprite: 7 pixels wide, a superset of the 5×5 window around the centre.
    vec2 target = size + 2.0 * pad;
    gl_Position = vec4(2.0 * (p.x + pad) / target.x - 1.0, 1.0 - 2.0 * (p.y + pad) / target.y, 0.0, 1.0);
    gl_PointSize = float(2 * STAR_PSF_RADIUS_PX + 3);
}
