#version 430
// Anti-aliased lines from the edge masks over the shaded image, widths relative to the image
// height (Martin 1989 weights, Gooch 1998 fig. 3.6).  Runs on the listed tiles only
// (line_tiles.vert) and blends onto the shaded image with (ONE, ONE_MINUS_SRC_ALPHA):
// dst' = mix(mix(dst, white, w), black, b) = dst (1 - w)(1 - b) + w (1 - b).
#include "gbuffer_fetch.glsl"

#ifndef LINE_RADIUS
#define LINE_RADIUS 1           // line search half-size (compiled in: the offsets' distances fold)
#endif
layout(r32ui, binding = 6) uniform readonly uimage2D u_edges;  // bits (1 contour, 2 crease, 4 part) | pass << 3
uniform uint u_pass;            // the edge pass whose bits count (older ones are stale)
uniform vec3 u_kind_width;      // full width in px of contour, crease, part lines (0: not drawn)
uniform vec3 u_kind_white;      // 1 where that kind is drawn white
uniform vec3 u_kind_reach;      // 0.5 * width + 0.5 (float32, as the shader would compute it)
uniform vec3 u_kind_fade;       // min(width, 1)
#ifndef DEPTH_WEIGHT
#define DEPTH_WEIGHT 0          // 1: width tapers with depth from 1 to u_thin at u_zrange
#endif
uniform float u_thin;
uniform vec2 u_zrange;

out vec4 o_color;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    // coverage of a disc of the line's width around every marked pixel centre, over the
    // (2r + 1)^2 offsets, the three kinds side by side
    float black = 0.0, white = 0.0;
    for (int dy = -LINE_RADIUS; dy <= LINE_RADIUS; ++dy)
    for (int dx = -LINE_RADIUS; dx <= LINE_RADIUS; ++dx) {
        ivec2 d = ivec2(dx, dy);
        ivec2 q = p + d;
        uint e = imageLoad(u_edges, q).r;      // 0 outside the image
        uint bits = (e >> 3) == u_pass ? e : 0u;
        float dist = length(vec2(d));
#if DEPTH_WEIGHT
        float z = part_at(q) == 0u ? u_zrange.y : depth_at(q);
        float t = clamp((z - u_zrange.x) / max(u_zrange.y - u_zrange.x, 1e-30), 0.0, 1.0);
        vec3 w = u_kind_width * mix(1.0, u_thin, t);   // lines under a pixel wide fade instead
        vec3 cov = clamp(0.5 * w + 0.5 - dist, 0.0, 1.0) * min(w, vec3(1.0));
#else
        vec3 cov = clamp(u_kind_reach - dist, 0.0, 1.0) * u_kind_fade;
#endif
        cov *= vec3(notEqual(uvec3(bits) & uvec3(1u, 2u, 4u), uvec3(0u))) * vec3(greaterThan(u_kind_width, vec3(0.0)));
        vec3 cw = cov * u_kind_white, cb = cov - cw;
        white = max(white, max(cw.x, max(cw.y, cw.z)));
        black = max(black, max(cb.x, max(cb.y, cb.z)));
    }
    float keep = 1.0 - black;
    o_color = vec4(vec3(white * keep), 1.0 - (1.0 - white) * keep);
}
