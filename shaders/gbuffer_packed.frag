#version 430
// G-buffer targets, packed for the full-screen passes (Renderer's own targets):
// 0: RGBA32F (unit normal turned toward the eye, linear view depth -z), so a neighbour's normal
//    and depth are one texelFetch; 1: R32UI part; 2: R32UI surface; 3: RG32F surface parameters.
// Only the part target (and the depth buffer) is cleared: every other target is read only where
// part != 0, and llvmpipe clears 128-bit formats slowly (about 5 ms per megapixel).
uniform bool u_ortho;

in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
flat in uint v_part;
flat in uint v_surface;

layout(location = 0) out vec4 o_geom;
layout(location = 1) out uint o_part;
layout(location = 2) out uint o_surface;
layout(location = 3) out vec2 o_uv;

void main() {
    vec3 n = normalize(v_normal);
    // the side the eye sees is the triangle's facing (see gbuffer.frag)
    if (!gl_FrontFacing) n = -n;
    vec3 v = u_ortho ? vec3(0.0, 0.0, 1.0) : normalize(-v_pos);
    float nv = dot(n, v);
    if (nv < 0.0) n = normalize(n - nv * v + 1e-6 * v);  // onto the tangent side: n . v >= 0
    o_geom = vec4(n, -v_pos.z);
    o_part = v_part;
    o_surface = v_surface;
    o_uv = v_uv;
}
