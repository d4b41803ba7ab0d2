// The G-buffer normal turned toward the eye (Saito & Takahashi 1990 store the visible side).
// The mesh winds its triangles S_u x S_v counter-clockwise, so a back-facing triangle is either
// the back of a sheet (flip the normal) or, on a closed surface, a sliver of the far side that
// the tessellated outline lets through at the silhouette, where the exact normal only just faces
// away (do not flip: the front-facing neighbours have that normal, and flipping it would draw a
// false crease along the silhouette).  The two are told apart by how far the exact normal faces
// away: |n . v| < BACK_SIDE_COS at a silhouette sliver.  On an open sheet seen from behind that
// band lies within R BACK_SIDE_COS^2 / 2 px (R its radius of curvature in px) of its own contour,
// under the contour line.  Last, the normal goes onto the eye's side of the tangent plane.
const float BACK_SIDE_COS = 0.1;

vec3 toward_eye(vec3 n, vec3 v, bool front_facing) {
    if (!front_facing && dot(n, v) < -BACK_SIDE_COS) n = -n;
    float nv = dot(n, v);
    if (nv < 0.0) n = normalize(n - nv * v + 1e-6 * v);  // onto the tangent side: n . v >= 0
    return n;
}

// The same with the view vector unnormalised, |v|^2 = vv (the G-buffer pass: no normalisation on
// the common path): n . v_hat < -c  <=>  n . v < 0 and (n . v)^2 > c^2 vv.
vec3 toward_eye_u(vec3 n, vec3 v, float vv, bool front_facing) {
    float nv = dot(n, v);
    if (!front_facing && nv < 0.0 && nv * nv > (BACK_SIDE_COS * BACK_SIDE_COS) * vv) { n = -n; nv = -nv; }
    if (nv < 0.0) n = normalize(n - (nv / vv) * v + (1e-6 * inversesqrt(vv)) * v);
    return n;
}
