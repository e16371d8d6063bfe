"""`python -m MetamoldWorkbench.core.prepare.decimate IN.stl OUT.stl N`: a closed mesh decimated to
about N triangles (pymeshlab's quadric edge collapse, topology kept), checked to be a closed
manifold of the same genus, written then renamed. The FreeCAD layer calls it after a sealing
dam edit (objects.metamold.body_with_dams), since pymeshlab cannot load inside FreeCAD.
Exit 0 on success; 3 with one line on stderr otherwise.
"""
import os
import sys


def main(argv):
    from ..io import meshio
    from . import meshlab
    from ..geometry.booleans import handles
    from ..mold.solids import from_manifold, to_manifold
    from .model import weld
    src, dst, n = argv[0], argv[1], int(argv[2])
    V, F = weld(*meshio.read_mesh(src))[:2]
    M0 = to_manifold(V, F)
    Vd, Fd = meshlab.decimate(V, F, n)
    M = to_manifold(Vd, Fd)
    if handles(M) != handles(M0) or len(M.decompose()) != 1:
        raise RuntimeError("decimation changed the body's topology")
    meshio.write_stl(dst + ".part.stl", *from_manifold(M))
    os.replace(dst + ".part.stl", dst)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except Exception as exc:
        sys.stderr.write(f"metamold: error: decimation failed: {exc}\n")
        sys.exit(3)
