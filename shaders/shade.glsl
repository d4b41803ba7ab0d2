// Tone shading of one foreground pixel (Gooch 1998 ch. 4.2, 5.2), shared by the composite's tone
// pass (composite.frag) and the edge pass when it shades as it goes (edges.frag with SHADE 1).
// Needs gbuffer_fetch.glsl.  HAS_METAL 0 leaves the metal stripes out.
#ifndef HAS_METAL
#define HAS_METAL 1
#endif
#include "tone.glsl"

#ifndef SURF_COLOR
#define SURF_COLOR 0            // 1: some surfaces have their own colour (u_surfcolors)
#endif
#if HAS_METAL || SURF_COLOR
layout(r32ui, binding = 4) uniform readonly uimage2D u_surface;
#endif
#if HAS_METAL
layout(rg32f, binding = 5) uniform readonly image2D u_uv;
#endif
uniform sampler2D u_materials;  // (n_parts + 1) x 1 RGBA32F: k_d, a = 1 for metal
uniform sampler2D u_surfinfo;   // (n_surf + 1) x 1 RGBA32F: metal axis, lo, hi, white band
#if SURF_COLOR
uniform sampler2D u_surfcolors; // (n_surf + 1) x 1 RGBA32F: the surface's own k_d, a = 1 where it has one
#endif

uniform vec3 u_light;           // unit, toward the light, view space
uniform vec4 u_gooch;           // b, y, alpha, beta
uniform float u_shininess;
uniform float u_bands[20];

// MODE (SHADING_MODES: 0 gooch, 1 two-light, 2 phong, 3 diffuse, 4 none) and HIGHLIGHTS are
// compiled in: llvmpipe computes both operands of a select and both sides of a branch whose
// pixels disagree, so each program holds one tone model only
#ifndef MODE
#define MODE 0
#endif
#ifndef HIGHLIGHTS
#define HIGHLIGHTS 1
#endif

// n: the pixel's G-buffer normal (the caller has loaded it)
vec3 shade(ivec2 p, uint part, vec3 n) {
    vec4 mat = texelFetch(u_materials, ivec2(int(part), 0), 0);
    vec3 kd = mat.rgb;
#if SURF_COLOR
    vec4 own = texelFetch(u_surfcolors, ivec2(int(imageLoad(u_surface, p).r), 0), 0);
    if (own.a > 0.5) kd = own.rgb;
#endif
#if MODE == 4
    return kd;
#else
    float nl = dot(n, u_light);
#if MODE == 0
    vec3 c = gooch_tone(nl, kd, u_gooch);
    bool spec = HIGHLIGHTS != 0;
#elif MODE == 1
    vec3 c = two_light_tone(nl, kd, u_gooch);
    bool spec = false;   // ch. 5.2: Phong highlight off in the two-light approximation
#elif MODE == 2
    vec3 c = diffuse_tone(nl, kd);
    bool spec = true;
#else
    vec3 c = diffuse_tone(nl, kd);
    bool spec = false;
#endif
#if HAS_METAL
    if (mat.a > 0.5) {          // metal: stripes along the parametric axis of greater curvature
        uint s = imageLoad(u_surface, p).r;
        vec4 info = texelFetch(u_surfinfo, ivec2(int(s), 0), 0);
        vec2 uv = imageLoad(u_uv, p).rg;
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
    }
#endif
#if MODE == 0 || MODE == 2
    if (spec) c = mix(c, vec3(1.0), phong_specular(n, u_light, view_dir(p), u_shininess));
#endif
    return clamp(c, 0.0, 1.0);
#endif
}

