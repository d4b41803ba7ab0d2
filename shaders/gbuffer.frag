#version 430
// G-buffer targets: linear depth (R32F), normal turned toward the eye (RGBA32F),
// part (R32UI), surface (R32UI), surface parameters (RG32F).
uniform bool u_ortho;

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
    vec3 n = normalize(v_normal);
    // The mesh winds its triangles S_u x S_v counter-clockwise, so the facing of the triangle
    // tells which side of the sheet the eye sees; interpolated normals may lean slightly past
    // the silhouette, so the side is taken from the triangle, not from the sign of n . v.
    if (!gl_FrontFacing) n = -n;
    vec3 v = u_ortho ? vec3(0.0, 0.0, 1.0) : normalize(-v_pos);
    float nv = dot(n, v);
    if (nv < 0.0) n = normalize(n - nv * v + 1e-6 * v);  // onto the tangent side: n . v >= 0
    o_depth = -v_pos.z;
    o_normal = vec4(n, 0.0);
    o_part = v_part;
    o_surface = v_surface;
    o_uv = v_uv;
}
