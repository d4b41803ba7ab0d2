#version 430
// The mesh's smooth contour (Hertzmann & Zorin 2000) in this view, appended to the line pieces
// after the open boundary's (pieces.comp places the crossings on them all): one invocation per
// triangle; where the vertices' g = n . (eye - p) differ in sign, the zeros of g on the two
// sign-changing edges, each lifted off the flat triangle by the halved Phong sagitta along the
// interpolated normal (shaders/gbuffer_packed.frag), make one piece.  Positions and normals are
// the G-buffer pass's view-space vertex buffers, g per vertex beside them
// (gbuffer.MeshBuffers.vertex_g): a triangle loads its three g first, and the few that the
// contour crosses load the rest.  gbuffer_npr/mesh_edges.py contour_segments is
// the numpy mirror.
layout(local_size_x = 128) in;
uniform ivec2 u_size;
uniform bool u_ortho;
uniform float u_focal;
struct Piece { vec4 a; vec4 b; };   // window x, y (y up), view depth; a.w: the part number's bits
layout(std430, binding = 4) buffer Pieces { Piece pieces[]; };
// the dispatch of pieces.comp, (groups, 1, 1), and the number of pieces
layout(std430, binding = 5) buffer Count { uint groups_x; uint groups_y; uint groups_z; uint n_pieces; };
uniform uint u_capacity;
layout(std430, binding = 0) readonly buffer Positions { float vp[]; };
layout(std430, binding = 1) readonly buffer Normals { float vn[]; };
layout(std430, binding = 2) readonly buffer Parts { uint vpart[]; };
layout(std430, binding = 3) readonly buffer Triangles { uint tri[]; };
layout(std430, binding = 6) readonly buffer VertexG { float vg[]; };
uniform uint u_n_triangles;
uniform uint u_row;          // invocations per row of work groups (a 2D dispatch past 65535 groups)
uniform float u_near;       // pieces with an end nearer than this are left out (perspective)

vec3 at(uint i) { return vec3(vp[3u * i], vp[3u * i + 1u], vp[3u * i + 2u]); }
vec3 nat(uint i) { return vec3(vn[3u * i], vn[3u * i + 1u], vn[3u * i + 2u]); }

vec3 window(vec3 q) {       // window x, y (y up) and view depth
    vec2 xy = u_ortho ? q.xy : q.xy / -q.z;
    return vec3(0.5 * vec2(u_size) + u_focal * xy, -q.z);
}


// the zero of g on edge (i, j), lifted by the halved Phong sagitta
vec3 lifted(vec3 pi, vec3 pj, vec3 ni, vec3 nj, float gi, float gj) {
    float w = gi / (gi - gj);
    vec3 X = mix(pi, pj, w);
    vec3 nI = normalize(mix(ni, nj, w));
    float sag = 0.5 * ((1.0 - w) * dot(pi - X, ni) + w * dot(pj - X, nj));
    return X + sag * nI;
}

void main() {
    uint t = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * u_row;
    if (t >= u_n_triangles) return;
    uint i0 = tri[3u * t], i1 = tri[3u * t + 1u], i2 = tri[3u * t + 2u];
    float g0 = vg[i0], g1 = vg[i1], g2 = vg[i2];
    bool s0 = g0 < 0.0, s1 = g1 < 0.0, s2 = g2 < 0.0;
    if (s0 == s1 && s1 == s2) return;
    vec3 p0 = at(i0), p1 = at(i1), p2 = at(i2);
    vec3 n0 = nat(i0), n1 = nat(i1), n2 = nat(i2);
    // two of the three edges change sign: (0, 1) and (1, 2), (0, 1) and (2, 0), or (1, 2) and (2, 0)
    vec3 qa, qb;
    if (s0 != s1) {
        qa = lifted(p0, p1, n0, n1, g0, g1);
        qb = s1 != s2 ? lifted(p1, p2, n1, n2, g1, g2) : lifted(p2, p0, n2, n0, g2, g0);
    } else {
        qa = lifted(p1, p2, n1, n2, g1, g2);
        qb = lifted(p2, p0, n2, n0, g2, g0);
    }
    if (!u_ortho && (-qa.z <= u_near || -qb.z <= u_near)) return;
    uint slot = atomicAdd(n_pieces, 1u);
    if (slot >= u_capacity) return;
    atomicMax(groups_x, slot / 64u + 1u);
    pieces[slot] = Piece(vec4(window(qa), uintBitsToFloat(vpart[i0])), vec4(window(qb), 0.0));
}
