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
#include "crossings.glsl"
uniform ivec2 u_size;

void main() {
    uint tile = lt_tiles[gl_WorkGroupID.x];
    ivec2 q = ivec2(tile & 0xffffu, tile >> 16) * TILE + ivec2(gl_LocalInvocationID.xy);
    if (q.x >= u_size.x || q.y >= u_size.y) return;
    if (kinds_of(imageLoad(u_cross_h, q).r) != 0u) list_cross(q, 0u);
    if (kinds_of(imageLoad(u_cross_v, q).r) != 0u) list_cross(q, 1u);
}
