"""Positive genus: tunnel loops and topological membranes (paper §4.5, Fig. 9; §5.1).

For a closed surface S of genus g > 0 bounding a solid I (outside: O), a silicone piece could wrap
through a tunnel and never come off. §4.5 fixes this with *membranes*: thin surfaces spanning the
*tunnel loops* (loops of S that are non-trivial on S but bound a disk in O; they hug the holes),
appended to the mesh so that its genus drops to 0. After segmentation, a membrane whose two sides
carry one label is kept (it becomes a cut in the silicone, a blade in the metamold); the others
are dropped.

What is implemented (our own code; the paper's Dey et al. 2013 / ReebHanTun is not used):

1. **Homology coordinates** by tree-cotree (Eppstein 2003; Erickson & Whittlesey 2005): a
   shortest-path tree T, a dual spanning tree C of the edges not in T, and the 2g leftover edges.
   Each leftover edge x_j defines a Z2 cocycle (the primal edges crossed by the dual cycle of
   C + x_j); the Z2 homology class of any edge cycle is its 2g-bit parity vector against those
   cocycles (``_Topo.bits``).
2. **Greedy shortest loops** (Erickson & Whittlesey 2005, "Greedy optimal homotopy and homology
   generators"): every non-tree edge uv of a shortest-path tree rooted at x closes the loop
   x~u, uv, v~x; its class is a XOR of tree potentials. Roots are farthest-point samples (E&W use
   every vertex; sampling is the approximation, tightened in step 4).
3. **Tunnel / handle classification by linking numbers** (the idea of Dey, Li, Sun & Cohen-Steiner
   2008, via Alexander duality): a loop c is a tunnel loop iff c pushed outside has linking number
   0 (mod 2) with every loop pushed inside, i.e. it is null in H1(O). We push a shortest 2g-basis
   slightly outside/inside along vertex normals and evaluate the discrete Gauss linking integral
   exactly (per segment pair solid angles, Klenin & Langowski 2000); the result gives a Z2 linear
   test of tunnel-ness for any class.
4. **Selection and tightening**: g times, the shortest candidate loop whose class is a tunnel
   class independent of those already chosen and that touches no loop already chosen (so the
   loops are vertex-disjoint and can be cut independently; if none of the pooled candidates
   qualifies, trees are recomputed on the mesh minus the chosen loops). Each loop is then
   tightened greedily, keeping its Z2 homology class: re-rooted shortest-path trees at vertices
   of the loop and their 1-ring, then windows of the loop replaced by shortest paths.

Membranes (``add_membranes``): instead of the paper's screened Poisson reconstruction on points
sampled along the loop, each membrane is a *discrete minimal disk* spanning the loop exactly:
a Delaunay disk whose boundary vertices *are* the loop vertices, embedded by harmonic extension
followed by Pinkall & Polthier (1993) minimal-surface iterations. Reason: the membrane has to be
glued edge to edge to the two sides of the cut so that the result is a closed manifold; a Poisson
surface would have to be trimmed to the loop and re-stitched, which is fragile. The §5.1
orientation is kept as a boundary condition: a fixed collar ring makes the membrane leave the
loop along the model's outward normal (its normal there is model normal x loop tangent), which
stops the disk from dipping into the solid beside a zig-zag loop.

Approximations and limits (README):

- Loops are short but not certified shortest (sampled roots, greedy tightening).
- The loops are vertex-disjoint by construction; membranes of different loops are not checked
  against each other or against far parts of the model (a minimal disk of a very non-planar
  tunnel loop could in principle cross the model; the tests check it does not on the models).
- Solid membranes are thin slabs (default 2% of the mean edge) pinched to zero thickness along
  the loop, where the two copies meet the duplicated loop vertices.
- For a knotted solid the tunnel class bounds a Seifert surface, not a disk, outside; the
  spanning disk then crosses the model.
- Genus at most 32 (classes are 64-bit masks); meshes must be closed, manifold, oriented.
"""
from .loops import linking_number, tunnel_loops, handle_loops  # noqa: F401
from .membranes import (membrane_disk, add_membranes, resolve_membranes,  # noqa: F401
                        render_loops_png, membrane_cuts)
