#version 300 es
// The headset's HUD: its text, drawn over the view with its alpha (xr.js blends it).
precision mediump float;
uniform sampler2D hud;
in vec2 uv;
out vec4 fragColor;

void main() {
    fragColor = texture(hud, uv);
}
