#version 430
// Strokes, step 1: the edge pass's crossings joined into line segments in the dual cells (whose
// corners are pixel centres), the cells that hold one appended to the cell list
// (stroke_cells.glsl), from which strokes_scatter.comp writes the distance images.  One
// invocation per listed crossing (cross_list.glsl; an indirect dispatch), for the two cells on
// its sides; a cell is joined from its first edge that holds a crossing, so once.
//
// The crossings lie on the edges of the dual grid; inside each cell they are joined as marching
// squares joins the zero crossings of a field: two crossings make one segment, three a
// T-junction (the two on opposite edges make the through line, the third a stub to its nearest
// point on it), four two segments (the pairing of equal kinds, else the shorter one).  A
// crossing with no partner in either of its cells ends the line there, so a lone crossing draws
// nothing, and nor does the ring of crossings around a pixel unlike all four of its neighbours
// (a pinhole).
// gbuffer_npr/strokes.py holds the same rules.
layout(local_size_x = 64) in;
#ifndef LINE_RADIUS
#define LINE_RADIUS 1               // K: pixels farther than K + 1 from a line get none of its ink
#endif
#include "cross_list.glsl"
#include "stroke_cells.glsl"
uniform ivec2 u_size;
#include "crossings.glsl"

vec2 closest(vec2 p, vec2 a, vec2 b) {
    vec2 ab = b - a;
    float h = clamp(dot(p - a, ab) / max(dot(ab, ab), 1e-12), 0.0, 1.0);
    return a + h * ab;
}

// whether pixel q differs from all four of its neighbours (a crossing on each of its pairs): a
// pinhole or a one-pixel island, whose ring of crossings would draw a dot
bool isolated(ivec2 q) {
    return kinds_of(imageLoad(u_cross_h, q).r) != 0u && kinds_of(imageLoad(u_cross_h, q - ivec2(1, 0)).r) != 0u
        && kinds_of(imageLoad(u_cross_v, q).r) != 0u && kinds_of(imageLoad(u_cross_v, q + ivec2(0, 1)).r) != 0u;
}

// cell c (lower-left corner at pixel c's centre), from its edge `edge`
void cell(ivec2 c, int edge) {
    if (c.x < 0 || c.y < 0 || c.x >= u_size.x || c.y >= u_size.y) return;
    // edges in cyclic order: 0 bottom, 1 right, 2 top, 3 left; vertical pairs are stored at
    // their upper pixel, t from it downward
    uint e[4] = uint[](imageLoad(u_cross_h, c).r, imageLoad(u_cross_v, c + ivec2(1, 1)).r,
                       imageLoad(u_cross_h, c + ivec2(0, 1)).r, imageLoad(u_cross_v, c + ivec2(0, 1)).r);
    uint k[4] = uint[](kinds_of(e[0]), kinds_of(e[1]), kinds_of(e[2]), kinds_of(e[3]));
    if ((k[0] != 0u ? 0 : (k[1] != 0u ? 1 : (k[2] != 0u ? 2 : 3))) != edge) return;  // drawn from its first crossing
    int n = int(k[0] != 0u) + int(k[1] != 0u) + int(k[2] != 0u) + int(k[3] != 0u);
    vec2 x[4] = vec2[](vec2(t_of(e[0]), 0.0), vec2(1.0, 1.0 - t_of(e[1])), vec2(t_of(e[2]), 1.0),
                       vec2(0.0, 1.0 - t_of(e[3])));
    vec4 s0 = vec4(0.0), s1 = vec4(0.0);
    uint kinds = 0u;
    if (n == 2) {
        int f = k[0] != 0u ? 0 : (k[1] != 0u ? 1 : 2);
        int g = k[3] != 0u ? 3 : (k[2] != 0u ? 2 : 1);
        s0 = vec4(x[f], x[g]);
        // the ring of crossings around a pixel unlike all four of its neighbours (a pinhole in
        // the G-buffer, or a one-pixel island) would draw a dot: no segment across a corner
        // (edges f, g adjacent) whose corner pixel is isolated
        const ivec2 corner[4] = ivec2[](ivec2(1, 0), ivec2(1, 1), ivec2(0, 1), ivec2(0, 0));  // of edges (i, i + 1)
        bool ring = ((g - f) == 1 && isolated(c + corner[f])) || (f == 0 && g == 3 && isolated(c));
        kinds = !ring ? (k[f] | k[g]) : 0u;
    } else if (n == 3) {
        int m = k[0] == 0u ? 0 : (k[1] == 0u ? 1 : (k[2] == 0u ? 2 : 3));  // the empty edge
        int t1 = (m + 1) & 3, t2 = (m + 3) & 3, st = (m + 2) & 3;        // through line, stub
        s0 = vec4(x[t1], x[t2]);
        s1 = vec4(x[st], closest(x[st], x[t1], x[t2]));
        kinds = (k[t1] | k[t2]) | (k[st] << 3);
    } else if (n == 4) {
        bool cross_pair = k[0] == k[2] && k[1] == k[3] && k[0] != k[1];
        float la = length(x[0] - x[1]) + length(x[2] - x[3]);
        float lb = length(x[1] - x[2]) + length(x[3] - x[0]);
        ivec4 q = cross_pair ? ivec4(0, 2, 1, 3) : (la <= lb ? ivec4(0, 1, 2, 3) : ivec4(1, 2, 3, 0));
        s0 = vec4(x[q.x], x[q.y]);
        s1 = vec4(x[q.z], x[q.w]);
        kinds = (k[q.x] | k[q.y]) | ((k[q.z] | k[q.w]) << 3);
    }
    if (kinds == 0u) return;
    uint slot = atomicAdd(n_cells, 1u);
    atomicMax(groups_x, ((slot + 1u) * uint(NPIX * NPIX) + 63u) / 64u);
    cells[slot] = uvec4(uint(c.x) | uint(c.y) << 16, packUnorm4x8(s0), packUnorm4x8(s1), kinds);
}

void main() {
    uint n = gl_GlobalInvocationID.x;
    if (n >= cl_count) return;
    uint e = cl_entries[n];
    ivec2 q = ivec2(e & 0x7fffu, e >> 16);
    // a horizontal pair's crossing at q is the bottom edge of cell q and the top of cell q - (0, 1);
    // a vertical pair's (q, q - (0, 1)) the left edge of cell q - (0, 1) and the right of q - (1, 1)
    if (((e >> 15) & 1u) == 0u) {
        cell(q, 0);
        cell(q - ivec2(0, 1), 2);
    } else {
        cell(q - ivec2(0, 1), 3);
        cell(q - ivec2(1, 1), 1);
    }
}
