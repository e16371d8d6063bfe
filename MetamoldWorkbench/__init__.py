"""Metamold Workbench: computational design of silicone molds (Alderighi et al. 2018).

The package has two halves that never mix:

- ``core``: the engine, plain Python (numpy, scipy, pymeshlab, pyopencl, highspy, igl,
  networkx, manifold3d). It runs in its own process and never imports FreeCAD.
- ``objects``, ``make``, ``gui``, ``headless``: the thin FreeCAD layer.
"""
__version__ = "0.1.0"
