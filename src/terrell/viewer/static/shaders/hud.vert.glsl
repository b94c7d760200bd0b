#version 300 es
// The headset's HUD (xr.js): a quad in the seated space, drawn as a four-vertex triangle strip whose
// corners come from gl_VertexID; `transform` is projection · view⁻¹ · model of one eye.
uniform mat4 transform;
out vec2 uv;

void main() {
    vec2 corner = vec2(float(gl_VertexID & 1), float((gl_VertexID >> 1) & 1));
    // The texture's first row is the text's top line.
    uv = vec2(corner.x, 1.0 - corner.y);
    gl_Position = transform * vec4(corner - 0.5, 0.0, 1.0);
}
