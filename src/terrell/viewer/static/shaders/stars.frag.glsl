#version 300 es
// A star's splat (render/stars.py _deposit): each pixel of the star's 5×5 window gets its Gaussian
// share of the flux (normalised over the window), divided by the pixel's solid angle (flux →
// radiance), added to the linear composite by blending (ONE, ONE).
precision highp float;
precision highp int;
precision highp sampler2D;

uniform vec2 size;              // the image (pixels)
uniform float pad;              // pixels of the target round the image
uniform int projection_code;    // PROJECTION_PERSPECTIVE, _EQUIRECT, _FISHEYE_EQUIDISTANT, _FISHEYE_EQUISOLID
uniform vec4 camera;            // intrinsics (f_x, f_y, p_x, p_y), pixels

flat in vec3 flux;
flat in vec2 centre;
flat in ivec2 first;
flat in float inv_total;

out vec4 fragColor;

// TERRELL_CONSTANTS
// TERRELL_INCLUDE common.glsl

// 1 / the solid angle (sr) of pixel (i, j) from each projection's closed form at its centre, 0
// where a fisheye sees nothing (render/stars.py _solid_angles).
float inverse_pixel_solid_angle(int i, int j) {
    if (projection_code == PROJECTION_EQUIRECT) {
        float latitude = 0.5 * PI - (float(j) + 0.5) * PI / size.y;
        return 1.0 / ((2.0 * PI / size.x) * (PI / size.y) * max(cos(latitude), 1e-12));
    }
    float focal = camera.x;
    float px = float(i) + 0.5 - camera.z;
    float py = camera.w - (float(j) + 0.5);
    if (projection_code == PROJECTION_PERSPECTIVE) {
        // dΩ = (f_x²/f_y) dx dy / |q|³ with q = (x, y·f_x/f_y, f_x): f/|q|³ for square pixels.
        float y_scale = focal / camera.y;
        py *= y_scale;
        float q = sqrt(px * px + py * py + focal * focal);
        return q * q * q / (focal * y_scale);
    }
    float r = sqrt(px * px + py * py);
    if (projection_code == PROJECTION_FISHEYE_EQUISOLID) return r > 2.0 * focal ? 0.0 : focal * focal;  // r = 2f sin(α/2): r dr = f² sin α dα
    // Equidistant: r = f α, so dΩ = sin α / (f² α) · r dr dφ.
    float alpha = max(r / focal, 1e-9);
    return alpha > PI ? 0.0 : focal * focal * alpha / sin(alpha);
}

void main() {
    // This pixel in image coordinates (rows downwards; the target has `pad` pixels round the image).
    int i = int(gl_FragCoord.x) - int(pad);
    int j = int(size.y + 2.0 * pad) - 1 - int(gl_FragCoord.y) - int(pad);
    int width = int(size.x), height = int(size.y);
    if (i < first.x || i > first.x + 2 * STAR_PSF_RADIUS_PX || j < first.y || j > first.y + 2 * STAR_PSF_RADIUS_PX) discard;
    if (i < 0 || i >= width || j < 0 || j >= height) discard;
    vec2 offset = vec2(float(i), float(j)) + 0.5 - centre;
    float share = exp(-dot(offset, offset) / (2.0 * STAR_PSF_SIGMA_PX * STAR_PSF_SIGMA_PX)) * inv_total;
    fragColor = vec4(flux * (share * inverse_pixel_solid_angle(i, j)), 0.0);
}
