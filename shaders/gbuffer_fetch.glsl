// Reading the G-buffer targets at integer pixels (GL orientation: row 0 at the bottom).
// Pixels outside the image read as background; geom is meaningful only where part != 0.
uniform sampler2D u_geom;      // RGBA32F: unit normal toward the eye, view depth -z
uniform usampler2D u_part;     // R32UI part number, 0 background
uniform ivec2 u_size;          // W, H
uniform bool u_ortho;
uniform float u_focal;         // f_px

bool inside(ivec2 p) { return p.x >= 0 && p.y >= 0 && p.x < u_size.x && p.y < u_size.y; }

uint part_at(ivec2 p) { return inside(p) ? texelFetch(u_part, p, 0).r : 0u; }

vec4 geom_at(ivec2 p) { return texelFetch(u_geom, p, 0); }

float depth_at(ivec2 p) { return texelFetch(u_geom, p, 0).w; }

vec3 normal_at(ivec2 p) { return texelFetch(u_geom, p, 0).xyz; }

// unit vector from the surface point seen at pixel p toward the eye (view space)
vec3 view_dir(ivec2 p) {
    if (u_ortho) return vec3(0.0, 0.0, 1.0);
    float x = ((float(p.x) + 0.5) - 0.5 * float(u_size.x)) / u_focal;
    float y = ((float(p.y) + 0.5) - 0.5 * float(u_size.y)) / u_focal;
    vec3 v = vec3(-x, -y, 1.0);
    return v / sqrt(dot(v, v));
}
