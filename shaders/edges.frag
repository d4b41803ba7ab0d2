#version 430
// Edge masks from G-buffer discontinuities (Saito & Takahashi 1990); the same float32
// expressions as gbuffer_npr/edges.py (read its module notes for the method).
// Output bits: 1 contour, 2 crease, 4 part, stored with imageStore.
// Crossings (the strokes' input): for every pair (p, q) with a discontinuity, where between the
// two pixel centres the line crosses, t in [0, 1] from p toward q, with the pair's kind bits:
// pairs (x, x + (1, 0)) in u_cross_h at x, pairs (x, x - (0, 1)) (the next row down in the
// contract's row order) in u_cross_v at x, each coded t8 | kinds << 8 | pass << 12 (bit 11: the
// line pieces placed it, line_pieces.glsl).
//   contour: g = n . v falls to 0 at a smooth silhouette like the square root of the distance,
//     so g^2 is extrapolated linearly from the near pixel and its inner neighbour to its zero;
//   crease or part line: the two sides' w (affine in the pixel position over a plane) are
//     extrapolated across the pair and meet at the crossing;
//   the midpoint where neither estimate holds (a boundary rim, a tangent join).
//
// The pass runs on foreground pixels only (a depth test against the G-buffer's depth buffer,
// early fragment tests): nearer-pixel marking never marks a background pixel, and a sub-pixel
// contour placed on a background pixel is stored there by its foreground neighbour, which
// evaluates the very same pair (bits for both pixels of a pair come out of one evaluation).
// Background pixels keep the cleared 0.
#ifndef SUBPIXEL
#define SUBPIXEL 0          // 1: the sub-pixel contour and crossing placement (edges.py subpixel=True)
#endif
#ifndef SHADE
#define SHADE 0             // 1: also tone-shade the pixel into colour 0 (Renderer.draw_illustration)
#endif
#ifndef CROSS_LIST
#define CROSS_LIST 0        // 1: also list the crossings stored, for the strokes (cross_list.glsl)
#endif
#include "gbuffer_fetch.glsl"
#if SHADE
#include "shade.glsl"
out vec4 o_color;
#endif

uniform float u_thr;        // depth_jump_px / f_px (perspective) or depth_jump_px * ortho_height / H
uniform float u_cos_crease;

layout(early_fragment_tests) in;

#ifndef TILE
#define TILE 8
#endif
layout(r32ui, binding = 0) uniform writeonly uimage2D u_edges_img;  // bits | pass << 3 (older passes read as 0)
// the line pass's tiles: every TILE x TILE block within u_reach px of a marked pixel is listed
// once (an atomic flag per tile set to this pass's number, then an append to line_list.glsl's
// list: the flags need no clear); marked pixels are few
layout(r32ui, binding = 1) uniform coherent uimage2D u_tiles_img;
layout(r32ui, binding = 6) uniform writeonly uimage2D u_cross_h;  // t8 | kinds << 8 | placed << 11 | pass << 12
layout(r32ui, binding = 7) uniform writeonly uimage2D u_cross_v;
#include "line_list.glsl"
#if CROSS_LIST
#include "cross_list.glsl"
#else
void list_cross(ivec2 q, uint vertical) {}
#endif
uniform int u_reach;        // line search radius + 1 (a spilled bit lies one pixel away)

uniform uint u_pass;         // this pass's number (Renderer._next_pass): tile flags and edge bits carry it

void list_tile(ivec2 t) {
    if (imageAtomicExchange(u_tiles_img, t, u_pass) != u_pass) lt_tiles[atomicAdd(lt_count, 1u)] = uint(t.x) | (uint(t.y) << 16);
}

struct Px { bool fg; float w; float z; float g2; vec3 n; uint id; float sag; };

// one pixel from its part number and one RGBA32F texel (normal, depth); g^2 = (n . v)^2
Px load(ivec2 p) {
    Px r;
    uint raw = imageLoad(u_part, p).r;  // part number | sagitta << 16 (gbuffer_fetch.glsl)
    r.id = raw & 0xffffu;
    r.sag = float(int(raw) >> 16) * (1.0 / 256.0);
    r.fg = r.id != 0u;
    vec4 gm = geom_at(p);
    r.z = r.fg ? gm.w : 0.0;
    r.w = r.fg ? (u_ortho ? r.z : 1.0 / r.z) : 0.0;
    r.n = r.fg ? gm.xyz : vec3(0.0);
    float g = r.fg ? max(dot(r.n, view_dir(p)), 0.0) : 0.0;
    r.g2 = g * g;
    return r;
}

// bits for both pixels (p, q) of a pair with outer neighbours m (before p) and q2 (after q);
// `valid` false when p or q lies outside the image (the border is no edge); `cross` the pair's
// crossing code without the pass (t8 | kinds << 8), 0 when the pair holds no line
uvec2 pair_bits(Px m, Px p, Px q, Px q2, bool valid, vec2 axis, out uint cross) {
    float d = q.w - p.w;
    float eL = m.fg ? abs(d - (p.w - m.w)) : abs(d);
    float eR = q2.fg ? abs(d - (q2.w - q.w)) : abs(d);
    bool both = p.fg && q.fg;
    float thr = u_ortho ? u_thr : u_thr * max(p.w, q.w);
    bool jump = both && (min(eL, eR) > thr);
    bool p_near = both ? (p.z <= q.z) : p.fg;
    bool disc = jump || (p.fg != q.fg);
    bool shift = false;
    float t = 0.5;  // the crossing, from p toward q
    if (disc) {
        float gn = p_near ? p.g2 : q.g2;
        float gi = p_near ? m.g2 : q2.g2;
        bool fi = p_near ? m.fg : q2.fg;
        float slope = gi - gn;
        shift = SUBPIXEL != 0 && fi && (slope > 0.0) && (gn > 0.5 * slope) && (gn <= 1.5 * slope);
        float tn = 0.5;
        if (fi && slope > 0.0 && gn <= 1.25 * slope) tn = clamp(gn / slope, 0.0, 1.0);
        // near a smooth silhouette the true surface lies beyond the mesh by its sagitta, along
        // the normal, which there lies in the image plane: the line moves out by it, measured
        // along the pair's axis (toward the far pixel)
        Px nr = p_near ? p : q;
        vec2 out_dir = p_near ? axis : -axis;
        float along = dot(nr.n.xy, out_dir);
        if (nr.fg && gn < 0.1 && along > 0.05) tn = clamp(tn + nr.sag * dot(nr.n.xy, nr.n.xy) / along, 0.0, 1.0);
        t = p_near ? tn : 1.0 - tn;
    }
    uvec2 bits = uvec2(0u);
    bool mark_p = p_near != shift;   // the contour goes on p, else on q
    if (disc) bits |= mark_p ? uvec2(1u, 0u) : uvec2(0u, 1u);
    if (both && !jump) {
        // two sheets meeting: the pixel nearer the crossing of both sides' extrapolated w
        bool side_p = p_near;
        if (SUBPIXEL != 0) {
            float f_p = p.w - (q.w + q.w - q2.w);
            float f_q = (p.w + p.w - m.w) - q.w;
            if (m.fg && q2.fg && f_p * f_q < 0.0) side_p = abs(f_p) <= abs(f_q);
        }
        uint k = (dot(p.n, q.n) < u_cos_crease ? 2u : 0u) | (p.id != q.id ? 4u : 0u);
        bits |= side_p ? uvec2(k, 0u) : uvec2(0u, k);
        float sp = p.w - m.w, sq = q2.w - q.w, den = sp - sq;
        float xc = (q.w - p.w - sq) / den;
        if (m.fg && q2.fg && abs(den) > 0.0025 * thr && xc >= 0.0 && xc <= 1.0) t = xc;
    }
    uint kinds = bits.x | bits.y;
    // a depth jump between two pixels that graze one smooth surface, normals alike, with the far
    // pixel the nearer to where n . v reaches 0, is the surface's steep curvature just inside its
    // own silhouette (the true line is the silhouette pair's beyond it); at a real occluding
    // contour the near pixel is the one at its silhouette.  No stroke, though the mask keeps it.
    float g2_near = p_near ? p.g2 : q.g2, g2_far = p_near ? q.g2 : p.g2;
    if (jump && g2_near < 0.1 && g2_far < 0.9 * g2_near && dot(p.n, q.n) > 0.94) kinds &= ~1u;
    // a crease whose turn is spread over its neighbours (each neighbouring pair on both sides turns
    // the normal at least half as far: cos(pair) >= cos(2 x neighbour's)) is a smooth surface
    // curving hard within a pixel or two (a rolled lip), not a crease: no stroke, the mask keeps it
    if ((kinds & 2u) != 0u && m.fg && q2.fg) {
        float c = dot(p.n, q.n), cm = dot(m.n, p.n), cq = dot(q.n, q2.n);
        if (c >= 2.0 * cm * cm - 1.0 && c >= 2.0 * cq * cq - 1.0) kinds &= ~2u;
    }
    // a turn past 90 degrees next to a pixel seen edge-on (g < 0.1) is the two-sided normal
    // flipping toward the eye across a grazing surface, not a crease: no stroke
    if ((kinds & 2u) != 0u && min(p.g2, q.g2) < 0.01 && dot(p.n, q.n) < 0.0) kinds &= ~2u;
    cross = (valid && kinds != 0u) ? (uint(t * 255.0 + 0.5) | (kinds << 8)) : 0u;
    return valid ? bits : uvec2(0u);
}

void main() {
    ivec2 x = ivec2(gl_FragCoord.xy);
    // CPU pairs: horizontal (c, c+1); vertical (row r, row r+1) top-down = GL (y, y-1)
    const ivec2 H = ivec2(1, 0), V = ivec2(0, -1);
    // a cross-shaped stencil, each pixel loaded once
    Px c = load(x);
    Px h_1 = load(x - H), h1 = load(x + H), v_1 = load(x - V), v1 = load(x + V);
    Px h_2 = load(x - 2 * H), h2 = load(x + 2 * H), v_2 = load(x - 2 * V), v2 = load(x + 2 * V);
    uint cr, cl, cd, cu;
    uvec2 r = pair_bits(h_1, c, h1, h2, inside(x + H), vec2(H), cr);     // (c, right)
    uvec2 l = pair_bits(h_2, h_1, c, h1, inside(x - H), vec2(H), cl);    // (left, c)
    uvec2 d = pair_bits(v_1, c, v1, v2, inside(x + V), vec2(V), cd);     // (c, below in the CPU's rows)
    uvec2 u = pair_bits(v_2, v_1, c, v1, inside(x - V), vec2(V), cu);    // (above, c)
    uint bits = r.x | l.y | d.x | u.y;
    // each pair's crossing is stored at its first pixel, by that pixel or, when it is
    // background (no fragment), by the foreground second pixel: one writer per texel
    uint tag = u_pass << 12;
    if (cr != 0u) { imageStore(u_cross_h, x, uvec4(cr | tag)); list_cross(x, 0u); }
    if (!h_1.fg && cl != 0u) { imageStore(u_cross_h, x - H, uvec4(cl | tag)); list_cross(x - H, 0u); }
    if (cd != 0u) { imageStore(u_cross_v, x, uvec4(cd | tag)); list_cross(x, 1u); }
    if (!v_1.fg && cu != 0u) { imageStore(u_cross_v, x - V, uvec4(cu | tag)); list_cross(x - V, 1u); }
#if SHADE
    o_color = vec4(shade(x, c.id, c.n), 1.0);
#endif
    // the mask is cleared to 0 and only marked pixels store (a store costs per storing pixel on
    // llvmpipe, so storing 0 on every foreground pixel would cost a full-image write)
    if (bits != 0u) imageStore(u_edges_img, x, uvec4(bits | (u_pass << 3)));
    // a background neighbour has no fragment of its own: its (sub-pixel contour) bit from here
    uint spill = 0u;
    if (!h1.fg && r.y != 0u) imageStore(u_edges_img, x + H, uvec4(r.y | (u_pass << 3)));
    if (!h_1.fg && l.x != 0u) imageStore(u_edges_img, x - H, uvec4(l.x | (u_pass << 3)));
    if (!v1.fg && d.y != 0u) imageStore(u_edges_img, x + V, uvec4(d.y | (u_pass << 3)));
    if (!v_1.fg && u.x != 0u) imageStore(u_edges_img, x - V, uvec4(u.x | (u_pass << 3)));
    spill = (h1.fg ? 0u : r.y) | (h_1.fg ? 0u : l.x) | (v1.fg ? 0u : d.y) | (v_1.fg ? 0u : u.x);
    if ((bits | spill) != 0u) {
        ivec2 lo = max(x - u_reach, ivec2(0)) / TILE, hi = min(x + u_reach, u_size - 1) / TILE;
        for (int ty = lo.y; ty <= hi.y; ++ty)
            for (int tx = lo.x; tx <= hi.x; ++tx)
                list_tile(ivec2(tx, ty));
    }
}
