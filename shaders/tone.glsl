// Tone models (Gooch 1998 ch. 4.2, 5.2); gbuffer_npr/shading.py holds the numpy reference.
vec3 gooch_tone(float ndotl, vec3 kd, vec4 p) {   // p = (b, y, alpha, beta)
    vec3 k_cool = vec3(0.0, 0.0, p.x) + p.z * kd;
    vec3 k_warm = vec3(p.y, p.y, 0.0) + p.w * kd;
    float t = 0.5 * (1.0 + ndotl);                 // warm faces the light
    return t * k_warm + (1.0 - t) * k_cool;
}

// ch. 5.2: two OpenGL lights l and -l, colours +-(k_warm - k_cool)/2, ambient (k_cool + k_warm)/2,
// white object, no highlight: the fixed-function sum, with negative light colours
vec3 two_light_tone(float ndotl, vec3 kd, vec4 p) {
    vec3 k_cool = vec3(0.0, 0.0, p.x) + p.z * kd;
    vec3 k_warm = vec3(p.y, p.y, 0.0) + p.w * kd;
    vec3 ambient = 0.5 * (k_cool + k_warm);
    vec3 c1 = 0.5 * (k_warm - k_cool), c2 = 0.5 * (k_cool - k_warm);
    return ambient + c1 * max(ndotl, 0.0) + c2 * max(-ndotl, 0.0);
}

vec3 diffuse_tone(float ndotl, vec3 kd) { return kd * 0.1 + kd * max(ndotl, 0.0); }

float phong_specular(vec3 n, vec3 l, vec3 v, float shininess) {
    float nl = dot(n, l);
    if (nl <= 0.0) return 0.0;
    vec3 r = 2.0 * nl * n - l;
    return pow(max(dot(r, v), 0.0), shininess);
}
