// Contour crossings moved onto line pieces (gbuffer_npr/mesh_edges.py: the mesh's open boundary
// and its smooth contour), which know where a line lies inside a pixel pair better than the edge
// pass's pixel samples: contours.comp (one piece per contour triangle) and pieces.comp (the
// boundary's pieces) call refine_piece.  For every pair line a piece crosses (horizontal pairs
// (x, x + (1, 0)): the rows' centre lines; vertical pairs (x, x + (0, -1)): the columns'), the
// pair the crossing falls in takes it if it holds a contour whose nearer pixel shows the piece's
// part at its depth; else the neighbour pair nearer the crossing, which lies within half a pixel
// beyond its end (the true curve outside the mesh's chord), takes it clamped, on the same terms.
// gbuffer_npr/edges.py refine_crossings is the numpy mirror.
// Needs gbuffer_fetch.glsl (part and depth images, u_size, u_ortho, u_focal).
layout(r32ui, binding = 6) uniform uimage2D u_cross_h;  // t8 | kinds << 8 | placed << 11 | pass << 12
layout(r32ui, binding = 7) uniform uimage2D u_cross_v;
uniform uint u_pass;

float fg_depth(ivec2 p) { return part_at(p) != 0u ? depth_at(p) : 1.0 / 0.0; }

// pair (x, x + dir) takes crossing t (from x toward x + dir) of a piece of `part` at view depth zs
bool refine_pair(ivec2 x, ivec2 dir, float t, float zs, uint part) {
    if (t < -0.5 || t > 1.5 || !inside(x) || !inside(x + dir)) return false;
    bool horizontal = dir.x != 0;
    uint code = horizontal ? imageLoad(u_cross_h, x).r : imageLoad(u_cross_v, x).r;
    if ((code >> 12) != u_pass || ((code >> 8) & 1u) == 0u) return false;
    uint ip = part_at(x), iq = part_at(x + dir);
    if (ip != part && iq != part) return false;
    float zp = ip != 0u ? depth_at(x) : 1.0 / 0.0, zq = iq != 0u ? depth_at(x + dir) : 1.0 / 0.0;
    bool p_near = zp <= zq;
    if ((p_near ? ip : iq) != part) return false;
    ivec2 inner = p_near ? x - dir : x + 2 * dir;
    float zn = min(zp, zq), zf = max(zp, zq), zi = inside(inner) ? fg_depth(inner) : 1.0 / 0.0;
    // the piece belongs to the nearer pixel: within four times the near surface's depth step per
    // pixel plus four pixel footprints (a surface turning away at its silhouette steepens within
    // the pixel), and nearer it than half-way to the far pixel
    float px = u_ortho ? 1.0 / u_focal : zn / u_focal;
    float allow = 4.0 * (isinf(zi) ? 0.0 : abs(zn - zi)) + 4.0 * px;
    if (!isinf(zf)) allow = min(allow, 0.5 * (zf - zn));
    if (abs(zs - zn) > allow) return false;
    // placed (bit 11) beats the edge pass's own estimate, and of two pieces crossing one pair the
    // larger t wins: an atomic max, so the result does not hang on the order pieces run in
    uint c = (code & ~255u) | 2048u | uint(clamp(t, 0.0, 1.0) * 255.0 + 0.5);
    if (horizontal) imageAtomicMax(u_cross_h, x, c);
    else imageAtomicMax(u_cross_v, x, c);
    return true;
}

float depth_along(vec3 a, vec3 b, float s) {
    return u_ortho ? mix(a.z, b.z, s) : a.z * b.z / (b.z + s * (a.z - b.z));
}

// a piece from a to b: window x, y (pixels, y up) and view depth
void refine_piece(vec3 a, vec3 b, uint part) {
    // horizontal pairs: the lines y = row + 0.5
    int lo = int(ceil(min(a.y, b.y) - 0.5)), hi = int(floor(max(a.y, b.y) - 0.5));
    for (int row = lo; row <= min(hi, lo + 63); ++row) {
        float s = b.y != a.y ? clamp((float(row) + 0.5 - a.y) / (b.y - a.y), 0.0, 1.0) : 0.0;
        float X = mix(a.x, b.x, s), zs = depth_along(a, b, s);
        int k = int(floor(X - 0.5));
        float t = X - 0.5 - float(k);  // in [0, 1): the pair the crossing falls in, else the nearer neighbour
        if (!refine_pair(ivec2(k, row), ivec2(1, 0), t, zs, part))
            refine_pair(ivec2(t < 0.5 ? k - 1 : k + 1, row), ivec2(1, 0), t < 0.5 ? t + 1.0 : t - 1.0, zs, part);
    }
    // vertical pairs (x, x - (0, 1)): the lines x = col + 0.5, t = x.y + 0.5 - Y
    lo = int(ceil(min(a.x, b.x) - 0.5));
    hi = int(floor(max(a.x, b.x) - 0.5));
    for (int col = lo; col <= min(hi, lo + 63); ++col) {
        float s = b.x != a.x ? clamp((float(col) + 0.5 - a.x) / (b.x - a.x), 0.0, 1.0) : 0.0;
        float Y = mix(a.y, b.y, s), zs = depth_along(a, b, s);
        int j = int(ceil(Y - 0.5));
        float t = float(j) + 0.5 - Y;
        if (!refine_pair(ivec2(col, j), ivec2(0, -1), t, zs, part))
            refine_pair(ivec2(col, t < 0.5 ? j + 1 : j - 1), ivec2(0, -1), t < 0.5 ? t + 1.0 : t - 1.0, zs, part);
    }
}
