#version 430
// Edge masks from G-buffer discontinuities (Saito & Takahashi 1990); the same float32
// expressions as gbuffer_npr/edges.py (read its module notes for the method).
// Output bits: 1 contour, 2 crease, 4 part.
#include "gbuffer_fetch.glsl"

uniform float u_thr;        // depth_jump_px / f_px (perspective) or depth_jump_px * ortho_height / H
uniform float u_cos_crease;
uniform bool u_subpixel;

layout(location = 0) out uint o_bits;

struct Px { bool fg; float w; float z; float g2; vec3 n; uint id; };

Px load(ivec2 p) {
    Px r;
    r.id = part_at(p);
    r.fg = r.id != 0u;
    vec4 gm = geom_at(p);
    r.z = r.fg ? gm.w : 0.0;
    r.w = r.fg ? (u_ortho ? r.z : 1.0 / r.z) : 0.0;
    r.n = r.fg ? gm.xyz : vec3(0.0);
    float g = r.fg ? max(dot(r.n, view_dir(p)), 0.0) : 0.0;
    r.g2 = g * g;
    return r;
}

// bits for pixel p (want_p) or q of the pair (p, q) with outer neighbours m (before p) and q2
// (after q); `valid` false when p or q lies outside the image (the border is no edge)
uint pair_bits(Px m, Px p, Px q, Px q2, bool valid, bool want_p) {
    if (!valid) return 0u;
    float d = q.w - p.w;
    float eL = m.fg ? abs(d - (p.w - m.w)) : abs(d);
    float eR = q2.fg ? abs(d - (q2.w - q.w)) : abs(d);
    bool both = p.fg && q.fg;
    float thr = u_ortho ? u_thr : u_thr * max(p.w, q.w);
    bool jump = both && (min(eL, eR) > thr);
    bool p_near = both ? (p.z <= q.z) : p.fg;
    bool disc = jump || (p.fg != q.fg);
    bool shift = false;
    if (u_subpixel && disc) {
        float gn = p_near ? p.g2 : q.g2;
        float gi = p_near ? m.g2 : q2.g2;
        bool fi = p_near ? m.fg : q2.fg;
        float slope = gi - gn;
        shift = fi && (slope > 0.0) && (gn > 0.5 * slope) && (gn <= 1.5 * slope);
    }
    bool mine_near = want_p == p_near;    // this pixel is the nearer one of the pair
    uint bits = 0u;
    if (disc && (mine_near != shift)) bits |= 1u;
    if (both && !jump) {
        // two sheets meeting: the pixel nearer the crossing of both sides' extrapolated w
        bool side_p = p_near;
        if (u_subpixel) {
            float f_p = p.w - (q.w + q.w - q2.w);
            float f_q = (p.w + p.w - m.w) - q.w;
            if (m.fg && q2.fg && f_p * f_q < 0.0) side_p = abs(f_p) <= abs(f_q);
        }
        if (want_p == side_p) {
            if (dot(p.n, q.n) < u_cos_crease) bits |= 2u;
            if (p.id != q.id) bits |= 4u;
        }
    }
    return bits;
}

void main() {
    ivec2 x = ivec2(gl_FragCoord.xy);
    // a cross-shaped stencil, each pixel loaded once
    Px c = load(x);
    // CPU pairs: horizontal (c, c+1); vertical (row r, row r+1) top-down = GL (y, y-1)
    const ivec2 H = ivec2(1, 0), V = ivec2(0, -1);
    Px h_1 = load(x - H), h1 = load(x + H), v_1 = load(x - V), v1 = load(x + V);
    // every pair holds this pixel and a neighbour: all background, nothing to mark
    if (!(c.fg || h_1.fg || h1.fg || v_1.fg || v1.fg)) { o_bits = 0u; return; }
    Px h_2 = load(x - 2 * H), h2 = load(x + 2 * H), v_2 = load(x - 2 * V), v2 = load(x + 2 * V);
    uint bits = pair_bits(h_1, c, h1, h2, inside(x + H), true)
              | pair_bits(h_2, h_1, c, h1, inside(x - H), false)
              | pair_bits(v_1, c, v1, v2, inside(x + V), true)
              | pair_bits(v_2, v_1, c, v1, inside(x - V), false);
    o_bits = bits;
}
