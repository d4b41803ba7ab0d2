// The tiles that lines touch, listed on the GPU: a DrawArraysIndirectCommand (6 vertices from
// vertex 1, one instance per listed tile, base instance 1) followed by the tiles, x | y << 16.
// From its second word the command reads as a DispatchIndirectCommand too, (tiles, 1, 1): one
// work group per tile.  The edge pass appends the
// TILE x TILE blocks within reach of a marked pixel (once each: an atomic flag per tile), and
// the line pass draws those tiles alone (Renderer.draw_composite), so the line search never
// runs on the ~90% of an image that has no line near it.
layout(std430, binding = 0) buffer LineTiles {
    uint lt_vertices;       // 6: two triangles per tile
    uint lt_count;          // instances: tiles listed
    uint lt_first;          // 1 (line_tiles.vert counts corners from 1): a dispatch's y
    uint lt_base_instance;  // 1 (gl_InstanceID starts at 0 all the same): a dispatch's z
    uint lt_tiles[];
};
