// The edge pass's crossings, read only (cross_list.comp, strokes_cells.comp): horizontal pairs
// (x, x + (1, 0)) at x, vertical pairs (x, x - (0, 1)) at x, each t8 | kinds << 8 | placed << 11 |
// pass << 12 (edges.frag; line_pieces.glsl writes them read-write).
layout(r32ui, binding = 6) uniform readonly uimage2D u_cross_h;
layout(r32ui, binding = 7) uniform readonly uimage2D u_cross_v;
uniform uint u_pass;            // the edge pass whose crossings count (older ones are stale)

uint kinds_of(uint e) { return (e >> 12) == u_pass ? ((e >> 8) & 7u) : 0u; }
float t_of(uint e) { return float(e & 255u) * (1.0 / 255.0); }
