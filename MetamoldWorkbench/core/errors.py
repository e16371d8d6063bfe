"""One error type for everything the user can act on.

The CLI prints ``str(err)`` as a single line and exits with ``err.exit_code``.
"""


class MetamoldError(Exception):
    """A failure the user can fix: the message says what is wrong and what to do.

    Parameters
    ----------
    message : str
        One line, no trailing period needed. Newlines are folded to spaces.
    exit_code : int
        Process exit status the CLI uses (2 = bad input, 3 = engine failure, 4 = resources).
    """

    BAD_INPUT = 2
    ENGINE = 3
    RESOURCES = 4

    def __init__(self, message, exit_code=2):
        message = " ".join(str(message).split())
        super().__init__(message)
        self.exit_code = int(exit_code)


class ShutInPiece(MetamoldError):
    """A silicone piece is shut in by the model and the other pieces on the side it is
    poured from, so its metamold closes round it (a hollow in the print): neither poured
    nor lifted off. The pipeline segments again with one piece fewer (the CONTRACT's T is
    a bound) before it gives up with this message."""

    def __init__(self, index):
        self.index = int(index)
        super().__init__(f"metamold {index} came out closed round a hollow: silicone piece "
                         f"{index} is shut in by the model and the other pieces on the side "
                         "it would be poured from, so it could be neither poured nor lifted "
                         "off; try fewer pieces (--max-pieces 2) or another segmentation "
                         "(--faces, --directions)", 3)


class LinkedPiece(MetamoldError):
    """A silicone piece has a handle, so it would lock onto the cast (CONTRACT: every piece
    a topological ball once its channels are plugged). The pipeline retries it on a finer
    parting grid before it gives up with this message, which suggests a grid finer than
    the last it tried (``grid_cells``): fertility at 8,000 faces kept a handle at 186 cells
    and was designed at 260."""

    def __init__(self, index, box=None, grid_cells=None):
        where = ""
        if box is not None:
            lo, hi = box
            where = " within x {:.0f}..{:.0f}, y {:.0f}..{:.0f}, z {:.0f}..{:.0f} mm".format(
                *(v for pair in zip(lo, hi) for v in pair))
        finer = max(160, int(round(1.4 * grid_cells))) if grid_cells else 160
        grid = f" on a grid of {int(grid_cells)} cells" if grid_cells else ""
        super().__init__(
            f"silicone piece {index} came out with a handle{where} (not a topological ball "
            "once its channels are plugged), so it could not be pulled off the cast; this "
            f"version could not part this segmentation{grid}: try --grid-cells {finer} "
            "(slower), --max-pieces 3, or another --faces", exit_code=MetamoldError.ENGINE)
        self.index, self.box = index, box
