"""Toolbar commands (GUI only), one module per group: ``design`` (model to design),
``features`` (a Metamold's features), ``output`` (export, exploded view, casting sheet).
Thin: each picks its input, calls one function of MetamoldWorkbench.make (or starts an
engine job of gui/jobs.py, or opens gui/panels.py's panel) and echoes the equivalent script
line (STYLE.md example 5). Command names are frozen: users' toolbars and macros use them."""
import FreeCADGui

from MetamoldWorkbench.gui.commands.design import (  # noqa: F401
    _LAST_PANEL, CommandDesignMold, CommandImportModel, CommandPaintPiece, CommandRebuild,
    CommandShowMoldability, CommandShowSegmentation)
from MetamoldWorkbench.gui.commands.features import (  # noqa: F401
    CommandAddDam, CommandAddKey, CommandAddVent)
from MetamoldWorkbench.gui.commands.output import (  # noqa: F401
    CommandCastingSheet, CommandExplodedView, CommandExport)
from MetamoldWorkbench.gui.jobs import DesignJob, FieldsJob, RebuildJob  # noqa: F401
from MetamoldWorkbench.gui.panels import DesignPanel  # noqa: F401


def register():
    cmds = [("Metamold_Import", CommandImportModel()),
            ("Metamold_Design", CommandDesignMold()),
            ("Metamold_ShowSegmentation", CommandShowSegmentation()),
            ("Metamold_ShowMoldability", CommandShowMoldability()),
            ("Metamold_PaintPiece", CommandPaintPiece()),
            ("Metamold_Rebuild", CommandRebuild()),
            ("Metamold_AddVent", CommandAddVent()),
            ("Metamold_AddKey", CommandAddKey()),
            ("Metamold_AddDam", CommandAddDam()),
            ("Metamold_ExplodedView", CommandExplodedView()),
            ("Metamold_Export", CommandExport()),
            ("Metamold_CastingSheet", CommandCastingSheet())]
    for name, cmd in cmds:
        FreeCADGui.addCommand(name, cmd)
    return [name for name, _ in cmds]
