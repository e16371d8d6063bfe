"""Gives a document opened in the GUI its view providers (gui.viewproviders.attach_missing).

A mold.FCStd built headless carries no GuiDocument.xml, so its objects open with FreeCAD's
default look. This observer is installed when the GUI starts (InitGui.py), before any
workbench is chosen, and runs attach_missing once the document is restored or becomes
active (some FreeCAD versions do not signal the end of a restore to Python); it is
idempotent, so either signal may come first.
"""
import FreeCAD

_INSTALLED = []


def _later(doc_name):
    from PySide import QtCore

    def run():
        doc = FreeCAD.listDocuments().get(doc_name)
        if doc is None or getattr(doc, "Restoring", False):
            return
        try:
            from MetamoldWorkbench.gui import viewproviders
            viewproviders.attach_missing(doc)
        except Exception as exc:    # a view must never fail to open over our looks
            FreeCAD.Console.PrintWarning(f"Metamold: could not set the view of "
                                         f"{doc.Label}: {exc}\n")
    QtCore.QTimer.singleShot(0, run)


class DocumentObserver:
    def slotFinishRestoreDocument(self, doc):
        _later(doc.Name)

    def slotActivateDocument(self, doc):
        _later(doc.Name)


def install():
    """Install the observer once per session."""
    if not _INSTALLED:
        obs = DocumentObserver()
        FreeCAD.addDocumentObserver(obs)
        _INSTALLED.append(obs)
