#version 430
// G-buffer targets: linear depth (R32F), normal turned toward the eye (RGBA32F),
// part (R32UI), surface (R32UI), surface parameters (RG32F).
uniform bool u_ortho;
#include "orient.glsl"

in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
flat in uint v_part;
flat in uint v_surface;

layout(location = 0) out float o_depth;
layout(location = 1) out vec4 o_normal;
layout(location = 2) out uint o_part;
layout(location = 3) out uint o_surface;
layout(location = 4) out vec2 o_uv;

void main() {
    vec3 v = u_ortho ? vec3(0.0, 0.0, 1.0) : normalize(-v_pos);
    vec3 n = toward_eye(normalize(v_normal), v, gl_FrontFacing);
    o_depth = -v_pos.z;
    o_normal = vec4(n, 0.0);
    o_part = v_part;
    o_surface = v_surface;
    o_uv = v_uv;
}
