#version 430
// One quad per listed tile (line_list.glsl), instanced by an indirect draw (vertices 1 to 6).
#include "line_list.glsl"
#ifndef TILE
#define TILE 8
#endif
uniform ivec2 u_size;

void main() {
    const vec2 corner[6] = vec2[](vec2(0, 0), vec2(1, 0), vec2(0, 1), vec2(0, 1), vec2(1, 0), vec2(1, 1));
    uint t = lt_tiles[gl_InstanceID];
    vec2 org = vec2(float(t & 0xffffu), float(t >> 16)) * float(TILE);
    vec2 p = min(org + corner[gl_VertexID - 1] * float(TILE), vec2(u_size));
    gl_Position = vec4(p / vec2(u_size) * 2.0 - 1.0, 0.0, 1.0);
}
