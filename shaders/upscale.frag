#version 430
// The preview's motion frames: a frame drawn at a fraction of the window's resolution, stretched
// over the window with bilinear filtering (Viewer motion_scale).
uniform sampler2D u_frame;
uniform vec2 u_size;   // window framebuffer size in pixels
out vec4 o_color;

void main() {
    o_color = vec4(texture(u_frame, gl_FragCoord.xy / u_size).rgb, 1.0);
}
