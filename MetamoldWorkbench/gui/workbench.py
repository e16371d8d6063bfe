"""The workbench's GUI set-up: menus and toolbars, filled as commands are added."""
from MetamoldWorkbench import paths

try:
    from PySide import QtCore
    translate_noop = QtCore.QT_TRANSLATE_NOOP
except ImportError:  # pragma: no cover - PySide is always there in the GUI
    def translate_noop(context, text):
        return text

MENU_TEXT = translate_noop("Workbench", "Metamold")
TOOL_TIP = translate_noop("Workbench", "Design silicone molds and 3D-printed metamolds "
                          "for casting a model")
ICON = paths.icon("Metamold.svg")

COMMANDS = []


def initialize(workbench):
    """Register the commands and build the toolbar and menu of ``workbench``."""
    import FreeCAD
    import FreeCADGui
    from MetamoldWorkbench.gui import commands
    FreeCADGui.addLanguagePath(paths.TRANSLATIONS)
    from MetamoldWorkbench.gui import preferences
    preferences.register()
    if not COMMANDS:
        COMMANDS.extend(commands.register())
    if COMMANDS:
        workbench.appendToolbar("Metamold", COMMANDS)
        workbench.appendMenu("&Metamold", COMMANDS)
    FreeCAD.Console.PrintLog("Metamold workbench initialized\n")
