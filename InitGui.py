# FreeCAD exec()s this file when the GUI starts, with no __file__: import from the package.
import FreeCADGui


class MetamoldWorkbench(FreeCADGui.Workbench):
    """Silicone molds and 3D-printed metamolds for casting a model (Alderighi et al. 2018)."""

    import MetamoldWorkbench.gui.workbench as _wb
    MenuText = _wb.MENU_TEXT
    ToolTip = _wb.TOOL_TIP
    Icon = _wb.ICON
    del _wb

    def Initialize(self):
        from MetamoldWorkbench.gui import workbench
        workbench.initialize(self)

    def Activated(self):
        pass

    def Deactivated(self):
        pass

    def GetClassName(self):
        return "Gui::PythonWorkbench"


FreeCADGui.addWorkbench(MetamoldWorkbench())

# a mold.FCStd built headless gets its icons, colours and nesting when opened, in any workbench
from MetamoldWorkbench.gui import observer as _observer  # noqa: E402

_observer.install()
del _observer
