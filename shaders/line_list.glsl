// The tiles that lines touch, listed on the GPU: a DrawArraysIndirectCommand (6 vertices, one
// instance per listed tile) followed by the tiles, x | y << 16.  The edge pass appends the
// TILE x TILE blocks within reach of a marked pixel (once each: an atomic flag per tile), and
// the line pass draws those tiles alone (Renderer.draw_composite), so the line search never
// runs on the ~90% of an image that has no line near it.
layout(std430, binding = 0) buffer LineTiles {
    uint lt_vertices;       // 6: two triangles per tile
    uint lt_count;          // instances: tiles listed
    uint lt_first;
    uint lt_base_instance;
    uint lt_tiles[];
};
