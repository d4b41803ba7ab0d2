#version 430
// Contour crossings onto the line pieces (line_pieces.glsl), one invocation a piece: the open
// boundary's (uploaded once per mesh, in world coordinates relative to the mesh's origin, projected
// here), then the smooth contour's (appended by contours.comp in window coordinates; it also sets
// this dispatch's size, an indirect dispatch, and the count).
layout(local_size_x = 64) in;
#include "gbuffer_fetch.glsl"
#include "line_pieces.glsl"
struct Piece { vec4 a; vec4 b; };   // window x, y (y up), view depth; a.w: the part number's bits
uniform uint u_n_world;     // the first pieces, the boundary's: world positions - the mesh origin
uniform mat3 u_rotation;    // world to view
uniform vec3 u_offset;      // R (origin - eye): view = R p + u_offset
layout(std430, binding = 4) readonly buffer Pieces { Piece pieces[]; };
uniform float u_near;

vec3 window(vec3 q) {       // window x, y (y up) and view depth, as contours.comp
    vec2 xy = u_ortho ? q.xy : q.xy / -q.z;
    return vec3(0.5 * vec2(u_size) + u_focal * xy, -q.z);
}

layout(std430, binding = 5) readonly buffer Count { uint groups_x; uint groups_y; uint groups_z; uint n_pieces; };

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= n_pieces) return;
    Piece p = pieces[i];
    vec3 a = p.a.xyz, b = p.b.xyz;
    if (i < u_n_world) {
        vec3 va = u_rotation * a + u_offset, vb = u_rotation * b + u_offset;
        if (!u_ortho && (-va.z <= u_near || -vb.z <= u_near)) return;
        a = window(va);
        b = window(vb);
    }
    refine_piece(a, b, floatBitsToUint(p.a.w));
}
