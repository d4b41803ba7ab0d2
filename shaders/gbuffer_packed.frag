#version 430
// G-buffer targets, packed for the full-screen passes (Renderer's own targets):
// 0: RGBA32F (unit normal turned toward the eye, linear view depth -z), so a neighbour's normal
//    and depth are one texelFetch; 1: R32UI part; with WITH_UV 2: R32UI surface, 3: RG32F uv.
// Only the part target (and the depth buffer) is cleared: every other target is read only where
// part != 0, and llvmpipe clears 128-bit formats slowly (about 5 ms per megapixel).
//
// Depth from the window coordinates: perspective -z = w_clip = 1 / gl_FragCoord.w (1/z is what
// the rasteriser interpolates exactly); orthographic -z = far - z_window (far - near) under the
// reversed-Z projection (gbuffer.projection_matrix).  The view direction of the pixel centre
// gl_FragCoord.xy is that of gbuffer_fetch.glsl's view_dir.
#ifndef WITH_UV
#define WITH_UV 1
#endif
uniform bool u_ortho;
#include "orient.glsl"
uniform vec2 u_center;      // W / 2, H / 2
uniform float u_focal;      // f_px
uniform vec2 u_ortho_depth; // far, far - near

in vec3 v_normal;
flat in uint v_part;
layout(location = 0) out vec4 o_geom;
layout(location = 1) out uint o_part;
#if WITH_UV
in vec2 v_uv;
flat in uint v_surface;
layout(location = 2) out uint o_surface;
layout(location = 3) out vec2 o_uv;
#endif

void main() {
    vec3 v = u_ortho ? vec3(0.0, 0.0, 1.0) : normalize(vec3((u_center - gl_FragCoord.xy) / u_focal, 1.0));
    vec3 n = toward_eye(normalize(v_normal), v, gl_FrontFacing);
    float depth = u_ortho ? u_ortho_depth.x - gl_FragCoord.z * u_ortho_depth.y : 1.0 / gl_FragCoord.w;
    o_geom = vec4(n, depth);
    o_part = v_part;
#if WITH_UV
    o_surface = v_surface;
    o_uv = v_uv;
#endif
}
