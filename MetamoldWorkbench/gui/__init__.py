"""The FreeCAD GUI layer: workbench, commands, view providers, task panels (GUI only)."""
