"""The Metamold engine, free of FreeCAD: one package per section of the paper
(docs/architecture.md).

Data flows one way: mesh -> fields -> labels -> surfaces -> solids.
"""
import os

#: the repository (or Addon Manager clone) this engine runs from: Resources/, headless/
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
