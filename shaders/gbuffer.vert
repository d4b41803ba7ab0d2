#version 430
// G-buffer pass (Saito & Takahashi 1990): view-space geometry, one draw, every target at once.
// Positions arrive in view space, computed in float64 relative to the eye on the CPU.
uniform mat4 u_proj;   // reversed-Z projection (glClipControl ZERO_TO_ONE)

in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in uint in_part;
in uint in_surface;

out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
flat out uint v_part;
flat out uint v_surface;

void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    v_uv = in_uv;
    v_part = in_part;
    v_surface = in_surface;
    gl_Position = u_proj * vec4(in_pos, 1.0);
}
