#version 430
// Composite: tone shading (Gooch / two-light / Phong / diffuse / metal) with white highlights,
// then anti-aliased lines from the edge masks, widths relative to the image height.
//
// Drawn as two full-screen passes depth-tested against the G-buffer's depth buffer (see
// fullscreen.vert): FG_PASS 1 shades the foreground, FG_PASS 0 fills the background; both draw
// the lines.  FG_PASS 2 does both in one pass with no depth test (a framebuffer of the caller's).  HAS_METAL 0 leaves the metal stripes out (llvmpipe would run them everywhere).
#include "gbuffer_fetch.glsl"

layout(early_fragment_tests) in;
#ifndef FG_PASS
#define FG_PASS 1
#endif
#ifndef HAS_METAL
#define HAS_METAL 1
#endif
#include "tone.glsl"

uniform int u_radius;           // line search half-size: a uniform, so the loops are not unrolled and
                                // stop once no pixel of a SIMD group is left in them (llvmpipe
                                // runs both sides of a branch, but leaves a loop that has no lanes)

uniform usampler2D u_edges;     // R8UI bits: 1 contour, 2 crease, 4 part
uniform sampler2D u_uv;         // RG32F
uniform usampler2D u_surface;   // R32UI
uniform sampler2D u_materials;  // (n_parts + 1) x 1 RGBA32F: k_d, a = 1 for metal
uniform sampler2D u_surfinfo;   // (n_surf + 1) x 1 RGBA32F: metal axis, lo, hi, white band

uniform vec3 u_light;           // unit, toward the light, view space
uniform int u_mode;             // 0 gooch, 1 two-light, 2 phong, 3 diffuse, 4 none
uniform vec4 u_gooch;           // b, y, alpha, beta
uniform bool u_highlights;
uniform float u_shininess;
uniform float u_bands[20];
uniform vec3 u_background;
uniform vec3 u_kind_width;      // full width in px of contour, crease, part lines (0: not drawn)
uniform vec3 u_kind_white;      // 1 where that kind is drawn white
uniform vec3 u_kind_reach;      // 0.5 * width + 0.5 (float32, as the shader would compute it)
uniform vec3 u_kind_fade;       // min(width, 1)
#ifndef DEPTH_WEIGHT
#define DEPTH_WEIGHT 0          // 1: width tapers with depth from 1 to u_thin at u_zrange
#endif
uniform float u_thin;
uniform vec2 u_zrange;
uniform usampler2D u_tiles;     // 1 where a line lies near this TILE x TILE block

#ifndef TILE
#define TILE 8
#endif

out vec4 o_color;

vec3 shade(ivec2 p, uint part) {
    vec3 n = normal_at(p);
    vec3 v = view_dir(p);
    vec4 mat = texelFetch(u_materials, ivec2(int(part), 0), 0);
    vec3 kd = mat.rgb;
    float nl = dot(n, u_light);
    vec3 c;
    bool spec = u_highlights;
    if (u_mode == 4) return kd;
#if HAS_METAL
    if (mat.a > 0.5) {          // metal: stripes along the parametric axis of greater curvature
        uint s = texelFetch(u_surface, p, 0).r;
        vec4 info = texelFetch(u_surfinfo, ivec2(int(s), 0), 0);
        vec2 uv = texelFetch(u_uv, p, 0).rg;
        float t = (info.x < 0.5 ? uv.x : uv.y);
        t = (info.z > info.y) ? (t - info.y) / (info.z - info.y) : 0.5;
        float x = clamp(t * 20.0 - 0.5, 0.0, 19.0);
        int i0 = int(floor(x));
        int i1 = min(i0 + 1, 19);
        int w = int(info.w + 0.5);
        float b0 = (i0 == w) ? 1.0 : u_bands[i0];
        float b1 = (i1 == w) ? 1.0 : u_bands[i1];
        c = vec3(mix(b0, b1, x - float(i0)));
        spec = false;
    } else
#endif
    if (u_mode == 0) {
        c = gooch_tone(nl, kd, u_gooch);
    } else if (u_mode == 1) {
        c = two_light_tone(nl, kd, u_gooch);
        spec = false;   // ch. 5.2: Phong highlight off in the two-light approximation
    } else if (u_mode == 2) {
        c = diffuse_tone(nl, kd);
        spec = true;
    } else {
        c = diffuse_tone(nl, kd);
        spec = false;
    }
    if (spec) c = mix(c, vec3(1.0), phong_specular(n, u_light, v, u_shininess));
    return clamp(c, 0.0, 1.0);
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
#if FG_PASS == 2
    uint part = texelFetch(u_part, p, 0).r;   // one pass over every pixel (any framebuffer)
    vec3 c = part == 0u ? u_background : shade(p, part);
#elif FG_PASS
    vec3 c = shade(p, texelFetch(u_part, p, 0).r);
#else
    vec3 c = u_background;
#endif
    // lines: coverage of a disc of the line's width around every marked pixel centre
    float black = 0.0, white = 0.0;
    if (texelFetch(u_tiles, p / TILE, 0).r == 0u) { o_color = vec4(c, 1.0); return; }
    // one loop over the (2r + 1)^2 offsets (a uniform count: not unrolled, so groups of pixels
    // with no line near leave it after one cheap iteration); the three kinds side by side
    int side = 2 * u_radius + 1;
    for (int i = 0; i < side * side; ++i) {
        ivec2 d = ivec2(i % side, i / side) - u_radius;
        ivec2 q = p + d;
        uint bits = inside(q) ? texelFetch(u_edges, q, 0).r : 0u;
        float dist = length(vec2(d));
#if DEPTH_WEIGHT
        float z = texelFetch(u_part, q, 0).r == 0u ? u_zrange.y : depth_at(q);
        float t = clamp((z - u_zrange.x) / max(u_zrange.y - u_zrange.x, 1e-30), 0.0, 1.0);
        vec3 w = u_kind_width * mix(1.0, u_thin, t);   // lines under a pixel wide fade instead
        vec3 cov = clamp(0.5 * w + 0.5 - dist, 0.0, 1.0) * min(w, vec3(1.0));
#else
        vec3 cov = clamp(u_kind_reach - dist, 0.0, 1.0) * u_kind_fade;
#endif
        cov *= vec3(notEqual(uvec3(bits) & uvec3(1u, 2u, 4u), uvec3(0u))) * vec3(greaterThan(u_kind_width, vec3(0.0)));
        vec3 cw = cov * u_kind_white, cb = cov - cw;
        white = max(white, max(cw.x, max(cw.y, cw.z)));
        black = max(black, max(cb.x, max(cb.y, cb.z)));
    }
    c = mix(c, vec3(1.0), white);
    c = mix(c, vec3(0.0), black);
    o_color = vec4(c, 1.0);
}
