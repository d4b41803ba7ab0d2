// The strokes' distance images (strokes_scatter.comp writes, strokes.comp reads), one per line kind
// (contour, crease, part): r32ui, the distance from the pixel centre to the nearest segment of
// that kind as 4095 less a 12-bit fixed point (DSCALE steps a pixel, up to LINE_RADIUS + 1
// pixels: nearer is all a line's ink needs) under the number of the edge pass that wrote it,
// u_tag = pass << 12.  A later pass's value is larger, so an atomic maximum both replaces an
// earlier pass's value and keeps the nearest segment of this one; a value with another tag (an
// earlier pass; 0, cleared) is no line.
// Needs LINE_RADIUS.
layout(r32ui, binding = 0) uniform uimage2D u_dist_contour;
layout(r32ui, binding = 1) uniform uimage2D u_dist_crease;
layout(r32ui, binding = 4) uniform uimage2D u_dist_part;
uniform uint u_tag;
#define DSCALE (4095.0 / float(LINE_RADIUS + 1))

void put_dist(ivec2 p, uint kinds, float d) {
    if (d >= float(LINE_RADIUS + 1)) return;
    uint v = u_tag | (4095u - uint(d * DSCALE + 0.5));
    if ((kinds & 1u) != 0u) imageAtomicMax(u_dist_contour, p, v);
    if ((kinds & 2u) != 0u) imageAtomicMax(u_dist_crease, p, v);
    if ((kinds & 4u) != 0u) imageAtomicMax(u_dist_part, p, v);
}

float dist_of(uint v) { return (v & ~4095u) == u_tag ? float(4095u - (v & 4095u)) * (1.0 / DSCALE) : 1e9; }

// the distances to the nearest contour, crease and part line (1e9: none within reach)
vec3 dists_at(ivec2 p) {
    return vec3(dist_of(imageLoad(u_dist_contour, p).r), dist_of(imageLoad(u_dist_crease, p).r),
                dist_of(imageLoad(u_dist_part, p).r));
}
