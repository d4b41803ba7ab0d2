#version 430
// Strokes, step 2: the listed cells' segments (stroke_cells.glsl) written to the distance images
// (stroke_dist.glsl) of the NPIX^2 pixels they can give ink, one invocation a cell and pixel, by
// atomic maxima: the result does not depend on the order cells run in.  Few cells hold a segment
// (about a line's length in pixels, against the listed tiles' area), so this costs less than
// every pixel reading NPIX^2 cells.
layout(local_size_x = 64) in;
#ifndef LINE_RADIUS
#define LINE_RADIUS 1
#endif
#include "stroke_dist.glsl"
#include "stroke_cells.glsl"

float seg_dist(vec2 p, vec4 s) {
    vec2 a = s.xy, ab = s.zw - s.xy;
    float h = clamp(dot(p - a, ab) / max(dot(ab, ab), 1e-12), 0.0, 1.0);
    return length(p - a - h * ab);
}

void main() {
    uint g = gl_GlobalInvocationID.x, n = g / uint(NPIX * NPIX), k = g % uint(NPIX * NPIX);
    if (n >= n_cells) return;
    uvec4 cell = cells[n];
    ivec2 c = ivec2(cell.x & 0xffffu, cell.x >> 16);
    // pixel c + d, whose centre is at d from the cell's lower-left corner (the centre of pixel c)
    ivec2 d = ivec2(int(k) % NPIX, int(k) / NPIX) - ivec2(LINE_RADIUS);
    vec2 pc = vec2(d);
    put_dist(c + d, cell.w & 7u, seg_dist(pc, unpackUnorm4x8(cell.y)));
    if ((cell.w >> 3) != 0u) put_dist(c + d, cell.w >> 3, seg_dist(pc, unpackUnorm4x8(cell.z)));
}
