#version 430
// One triangle covering the viewport (no vertex buffer: gl_VertexID).
// FULLSCREEN_Z -1 puts it at window depth 0 (GL's default clip control), the depth of the
// G-buffer's background under reversed-Z: a depth test against the G-buffer's depth buffer then
// runs a pass on the foreground only ('<') or the background only ('=='), skipping
// whole blocks of pixels on llvmpipe before any shading (a branch skips a block only when none
// of its pixels takes it).
#ifndef FULLSCREEN_Z
#define FULLSCREEN_Z 0.0
#endif
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, FULLSCREEN_Z, 1.0);
}
