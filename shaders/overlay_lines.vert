#version 430
// Geometric lines over the illustration: pixel coordinates (CONTRACT section 2, row 0 at the
// top) to clip space.  in_kind: 0 silhouette, 1 boundary, 2 crease.
in vec2 in_px;
in float in_kind;
uniform vec2 u_size;
out vec3 v_color;

void main() {
    gl_Position = vec4(2.0 * in_px.x / u_size.x - 1.0, 1.0 - 2.0 * in_px.y / u_size.y, 0.0, 1.0);
    v_color = in_kind < 0.5 ? vec3(0.9, 0.05, 0.05) : (in_kind < 1.5 ? vec3(0.0, 0.65, 0.1) : vec3(0.1, 0.3, 1.0));
}
