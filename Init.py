# FreeCAD exec()s this file at start-up (GUI and freecadcmd) with no __file__.
# The workbench needs nothing registered without the GUI: its FeaturePython classes are
# imported by documents that use them, from MetamoldWorkbench.objects.
