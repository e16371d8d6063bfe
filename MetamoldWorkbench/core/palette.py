"""The pieces' colours, one palette for the pictures (preview.png, exploded.png) and the
FreeCAD document, so piece i has one colour wherever a user sees it. Standard library only
(the FreeCAD layer imports it)."""

#: piece i: PIECE_RGB8[i % len(PIECE_RGB8)], 8-bit sRGB
PIECE_RGB8 = ((230, 97, 1), (94, 60, 153), (27, 158, 119), (231, 41, 138), (102, 166, 30),
              (230, 171, 2), (31, 120, 180), (166, 118, 29), (200, 200, 200), (120, 120, 120))


def piece_color(i):
    """Piece i's colour as FreeCAD takes it: (r, g, b) floats in 0..1."""
    r, g, b = PIECE_RGB8[i % len(PIECE_RGB8)]
    return (r / 255.0, g / 255.0, b / 255.0)
