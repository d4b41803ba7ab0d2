#version 430
// One fragment per TILE x TILE block: lists the block (line_list.glsl) when an edge pixel lies
// within LINE_RADIUS of it, for lines wider than the edge pass's own listing reaches.
#include "line_list.glsl"
#ifndef TILE
#define TILE 8
#endif
#ifndef LINE_RADIUS
#define LINE_RADIUS 2
#endif
layout(r32ui, binding = 6) uniform readonly uimage2D u_edges;  // bits | pass << 3
uniform uint u_pass;
uniform ivec2 u_size;
layout(location = 0) out uint o_any;

void main() {
    ivec2 t = ivec2(gl_FragCoord.xy);
    ivec2 lo = max(t * TILE - LINE_RADIUS, ivec2(0));
    ivec2 hi = min(t * TILE + TILE + LINE_RADIUS, u_size) - 1;
    uint any_bits = 0u;
    for (int y = lo.y; y <= hi.y; ++y)
        for (int x = lo.x; x <= hi.x; ++x)
            { uint e = imageLoad(u_edges, ivec2(x, y)).r; any_bits |= (e >> 3) == u_pass ? (e & 7u) : 0u; }
    o_any = any_bits != 0u ? 1u : 0u;
    if (any_bits != 0u) lt_tiles[atomicAdd(lt_count, 1u)] = uint(t.x) | (uint(t.y) << 16);
}
