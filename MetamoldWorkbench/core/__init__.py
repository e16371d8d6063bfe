"""The Metamold engine: one module per stage of the paper, free of FreeCAD.

Data flows one way: mesh -> fields -> labels -> surfaces -> solids.
"""
