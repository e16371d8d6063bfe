"""Segmentation into mold pieces by integer programming (paper §4.1, §4.3, §4.4).

Each face i gets one extraction direction d_j out of the k candidates D. Equation (1):

    E = sum_ij c_ij b_ij + lambda sum_(u,v) in I sum_j S^j_uv (b_uj XOR b_vj) + mu sum_j g_j

with the data cost ``c_ij = Area(f_i) * m_ij`` (see below), ``S^j_uv = A_uv N^j_uv``
(equation 2), ``lambda = 0.1`` and ``mu = 1/2 min_j mu_j`` (equation 3), subject to
``sum_j b_ij = 1``, g_j = 1 iff direction j is used, and ``2 <= sum_j g_j <= T``.

Units: the paper writes the data term as ``sum m_ij b_ij`` with a per-face m_ij and states that
both regularizers "depend linearly on face areas, hence they are expressed in the same base
unit". We therefore weight the data term by face area as well (``c_ij = A_i m_ij``, mm^2), so
that all three terms are areas and the energy does not depend on the mesh resolution; mu_j of
equation (3) is area-weighted the same way. For HiGHS all costs are multiplied by
``m / total_area`` (a mean face then costs about m_ij), because raw areas times m_ij are
below the solver's tolerances on normalised meshes; every reported objective and bound is
converted back to mm^2.

Two stages (§4.4), ``method="two_stage"`` (default):

1. the faces are clustered into q feature-aligned clusters (``clustering.cluster_faces``); a
   cluster's cost is the sum over its faces. Data + label cost over all allowed directions is an
   uncapacitated facility-location problem; for a fixed direction set S every cluster takes
   its cheapest direction, so it is ``min_S sum_c min_(j in S) C_cj + mu |S|`` over the sets
   S with the fixed directions and 2 <= |S| <= T. It is solved exactly (``_stage1``):
   (a) every pair of directions is evaluated (vectorised: k^2/2 x q additions; 0.15 s at
   k = 650, q = 1000); (b) sets of 3..T directions are excluded when a lower bound is not
   below the best pair: first the data-only bound ``sum_c min_j C_cj + 3 mu``, then the
   Lagrangian bound ``sum_c alpha_c + sum_(j in S) (mu - sum_c max(0, alpha_c - C_cj))``
   (assignment rows relaxed; valid for any alpha, alpha from a subgradient ascent); the
   triples that survive the bound are evaluated exactly, and when sets of >= 4 directions
   survive (T >= 4) or too many triples do, HiGHS solves the MIP (g binary, x continuous:
   integral for fixed g) of the sets of 3..T directions on the directions that survive the
   per-direction bound. A direction is removed (``removed_labels``) when every set that
   contains it is proven to cost more than the optimum. The stage-1 certificate is the
   enumeration itself (gap 0) or, where HiGHS ran, its proven MIP bound combined with the
   bounds of the excluded families. With the paper's mu (eq. 3) the label cost dominates
   (armadillo: data 188 vs mu 5021 in scaled units) and (b) never needs HiGHS.
   With a maximum occluded area the labels become capacitated: ``_stage1_capacitated``
   (LP column generation: start from ~100 directions, price the others from the assignment
   duals, add the negative ones; then a HiGHS MIP on the columns that survive the
   reduced-cost bound).
2. data + smoothing cost on the faces with only the directions H chosen by stage 1. With two
   labels one minimum s-t cut (scipy ``maximum_flow``) is the exact optimum. With more labels,
   alpha-expansion (Boykov et al. 2001; the pairwise term V(a, b) = S^a_uv + S^b_uv is a
   metric, so expansion moves are submodular) from the stage-1 labeling gives the solution;
   the bound is the Lagrangian decomposition of the linearised program (one binary min cut
   per label and subgradient step), or HiGHS's LP relaxation on small problems. Every cut
   first fixes the faces whose unary preference exceeds their total pairwise weight
   (persistency) and cuts only the rest (a band around the boundaries).

``method="exact"`` finds the global optimum of equation (1) on the faces over all allowed
directions by enumerating direction sets (pruned by a data-only bound), each solved as in
stage 2: for small k and meshes (tests, checks). One HiGHS MIP of equation (1) with b, g binary
and XOR linearised did not reach even a root bound in 60 s on 568 faces x 20 directions, so
that formulation is only used for the stage-2 programs (where its LP is nearly integral).

Approximations (README):
- max-flow capacities are integers (scipy requires int32): they are floored to a step of
  1e-9 of the total, so q x (integer max flow) is a feasible flow of the exact graph and the
  reported stage-2 bound is a proven lower bound; the cut itself is optimal up to one step
  per cut term (about 0.3% of the stage-2 energy at 60K faces).
- the two-stage result is a heuristic for equation (1) over all k directions (as in the paper):
  stage 1 ignores smoothing and works on clusters. The top-level certificate therefore has
  ``scope = "directions H"``: it bounds equation (1) over labelings that use >= 2 of the
  directions in H, not over all k.
- stage 1 with a small label weight (mu well below the paper's eq. 3, so that sets of 3 or
  more directions compete) can leave the exact route: HiGHS then gets the surviving
  directions and the time budget, and the gap it proves is reported (at k = 650, q = 1000,
  mu = 0.02 x eq. 3 it proved 11% in 30 s; the triple heuristic found the incumbent).
- alpha-expansion (3+ labels in stage 2) stops when a full cycle of moves lowers the energy
  by less than 0.5% (on armadillo at 60K faces with 3 directions cycles 3-6 gained 0.5%,
  0.26%, 0.2%, 0% at ~0.5 s per cut); its Lagrangian-decomposition bound is limited to
  15% of the stage's time, so 3-label certificates are loose (11-15% there).
- a maximum occluded area per piece in stage 2 is enforced with Lagrange multipliers on the
  min-cut / expansion solver (increased until satisfied), falling back to a HiGHS MIP on H;
  a stage-2 labeling that drops a required label (fixed direction, or below 2 pieces) is
  repaired by pinning the cheapest face to it and re-solving.
"""
from .energy import label_weight_mu, energy  # noqa: F401
from .segment import segment  # noqa: F401
from .transfer import transfer_labels  # noqa: F401
from .preview import render_segmentation_png  # noqa: F401
