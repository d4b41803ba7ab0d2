#version 430
// Strokes, step 3: anti-aliased lines along the cells' segments (strokes_cells.comp) over the
// shaded image, one work group per listed tile (line_list.glsl; an indirect dispatch), blended
// as lines.frag is, (ONE, ONE_MINUS_SRC_ALPHA): dst' = mix(mix(dst, white, w), black, b).
//
// A pixel's coverage is a box-filtered band of the line's width at its distance to the nearest
// segment of each kind (stroke_dist.glsl: the union of the capsules, round caps, solid joins); a
// line narrower than a pixel keeps a pixel's profile and scales its ink, so it fades evenly.
#ifndef TILE
#define TILE 8
#endif
layout(local_size_x = TILE, local_size_y = TILE) in;
#include "gbuffer_fetch.glsl"
#include "line_list.glsl"
layout(rgba8, binding = 6) uniform image2D u_out;  // the shaded image, RGBA8

#ifndef LINE_RADIUS
#define LINE_RADIUS 1               // K: pixels farther than K + 1 from a line get none of its ink
#endif
#include "stroke_dist.glsl"
uniform vec3 u_kind_width;      // full width in px of contour, crease, part lines (0: not drawn)
uniform vec3 u_kind_white;      // 1 where that kind is drawn white
#ifndef DEPTH_WEIGHT
#define DEPTH_WEIGHT 0          // 1: width tapers with depth from 1 to u_thin at u_zrange
#endif
uniform float u_thin;
uniform vec2 u_zrange;

void main() {
    uint tile = lt_tiles[gl_WorkGroupID.x];
    ivec2 p = ivec2(tile & 0xffffu, tile >> 16) * TILE + ivec2(gl_LocalInvocationID.xy);
    if (!inside(p)) return;
    vec3 drawn = vec3(greaterThan(u_kind_width, vec3(0.0)));
    vec3 w = u_kind_width;
#if DEPTH_WEIGHT
    // the taper at the nearest surface around the pixel (a line's background side takes its
    // foreground side's width)
    float z = 3.0e38;
    for (int k = 0; k < 9; ++k) {
        ivec2 q = p + ivec2(k % 3 - 1, k / 3 - 1);
        if (part_at(q) != 0u) z = min(z, depth_at(q));
    }
    z = z > 1.0e38 ? u_zrange.y : z;
    w *= mix(1.0, u_thin, clamp((z - u_zrange.x) / max(u_zrange.y - u_zrange.x, 1e-30), 0.0, 1.0));
#endif
    vec3 reach = 0.5 * max(w, vec3(1.0)) + 0.5, fade = min(w, vec3(1.0)) * drawn;
    vec3 dmin = dists_at(p);
    vec3 cov = clamp(reach - dmin, 0.0, 1.0) * fade;
    vec3 cw = cov * u_kind_white, cb = cov - cw;
    float black = max(cb.x, max(cb.y, cb.z)), white = max(cw.x, max(cw.y, cw.z));
    float keep = 1.0 - black;
    if (black == 0.0 && white == 0.0) return;
    vec4 src = vec4(vec3(white * keep), 1.0 - (1.0 - white) * keep);
    imageStore(u_out, p, src + imageLoad(u_out, p) * (1.0 - src.a));
}
