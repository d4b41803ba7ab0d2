// The crossing list: every pair crossing of an edge pass (the texels of u_cross_h and u_cross_v
// it stores), each x | vertical << 15 | y << 16, after the indirect dispatch of strokes_cells.comp,
// (groups, 1, 1), and their number.  edges.frag appends as it stores (CROSS_LIST 1), or
// cross_list.comp after an edge pass that did not; the renderer empties the list ((0, 1, 1, 0))
// before.  It has room for two crossings a pixel, all there can be.
layout(std430, binding = 1) buffer CrossList { uint cl_groups_x; uint cl_groups_y; uint cl_groups_z; uint cl_count; uint cl_entries[]; };

void list_cross(ivec2 q, uint vertical) {
    if (q.x < 0 || q.y < 0) return;
    uint slot = atomicAdd(cl_count, 1u);
    if ((slot & 63u) == 0u) atomicAdd(cl_groups_x, 1u);  // a group for every 64 (slots are unique)
    cl_entries[slot] = uint(q.x) | (vertical << 15) | (uint(q.y) << 16);
}
