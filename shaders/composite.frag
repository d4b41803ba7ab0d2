#version 430
// Composite, shading: tone (Gooch / two-light / Phong / diffuse / metal) with white highlights.
// A full-screen pass depth-tested against the G-buffer's depth buffer (see fullscreen.vert), so it
// runs on the foreground only; the background is a clear, and lines.frag draws the lines after.
// HAS_METAL 0 leaves the metal stripes out (llvmpipe would run them everywhere).
#include "gbuffer_fetch.glsl"

layout(early_fragment_tests) in;
#include "shade.glsl"

out vec4 o_color;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    o_color = vec4(shade(p, part_at(p), normal_at(p)), 1.0);
}
