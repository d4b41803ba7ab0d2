// The strokes' cell list: the dual cells that hold a segment (strokes_cells.comp appends them),
// each (x | y << 16 of its lower-left pixel, the first segment's ends as 4 unorm8 in the cell's
// coordinates, the second's, the kinds of both k0 | k1 << 3), after the indirect dispatch of
// strokes_scatter.comp, (groups, 1, 1): an invocation for each of a cell's NPIX^2 pixels), and
// their number.  The renderer empties the list ((0, 1, 1, 0)) before; it has room for every pixel.
// Needs LINE_RADIUS.
layout(std430, binding = 2) buffer CellList { uint groups_x; uint groups_y; uint groups_z; uint n_cells; uvec4 cells[]; };
#define NPIX (2 * LINE_RADIUS + 2)  // pixels per axis a cell's segments can give ink
