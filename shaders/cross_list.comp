#version 430
// The crossing list (cross_list.glsl) of an edge pass that did not list its crossings as it
// stored them: one invocation a pixel, one work group per listed tile (line_list.glsl; an indirect
// dispatch), since every crossing lies on a listed tile.
#ifndef TILE
#define TILE 8
#endif
layout(local_size_x = TILE, local_size_y = TILE) in;
#include "line_list.glsl"
#include "cross_list.glsl"
layout(r32ui, binding = 6) uniform readonly uimage2D u_cross_h;  // t8 | kinds << 8 | placed << 11 | pass << 12
layout(r32ui, binding = 7) uniform readonly uimage2D u_cross_v;
uniform uint u_pass;
uniform ivec2 u_size;

bool current(uint e) { return (e >> 12) == u_pass && ((e >> 8) & 7u) != 0u; }

void main() {
    uint tile = lt_tiles[gl_WorkGroupID.x];
    ivec2 q = ivec2(tile & 0xffffu, tile >> 16) * TILE + ivec2(gl_LocalInvocationID.xy);
    if (q.x >= u_size.x || q.y >= u_size.y) return;
    if (current(imageLoad(u_cross_h, q).r)) list_cross(q, 0u);
    if (current(imageLoad(u_cross_v, q).r)) list_cross(q, 1u);
}
