"""What the toolbar commands share: the active document's objects and the picked points."""
import contextlib

import FreeCAD
import FreeCADGui
from PySide import QtCore

translate = FreeCAD.Qt.translate if hasattr(FreeCAD, "Qt") else (lambda ctx, txt: txt)


@contextlib.contextmanager
def busy(message):
    """A wait cursor and ``message`` in the status bar while a command works in the GUI's
    thread (Export, Add dam): FreeCAD shows it is busy rather than looking frozen."""
    from PySide import QtGui
    QtGui.QApplication.setOverrideCursor(QtCore.Qt.WaitCursor)
    bar = FreeCADGui.getMainWindow().statusBar()
    bar.showMessage(message)
    QtGui.QApplication.processEvents()
    try:
        yield bar
    finally:
        bar.clearMessage()
        QtGui.QApplication.restoreOverrideCursor()


@contextlib.contextmanager
def progress_dialog(title, message, describe):
    """A progress dialog with Cancel (and the busy cursor) while a command works through
    its steps in the GUI's thread (Export's files, make.recompute's metamolds). Yields
    ``step(done, total, label)``, which shows ``describe(label, done + 1, total)`` and
    returns False once Cancel was pressed (``step.cancelled()`` says so after); the dialog
    closes when the block ends."""
    from PySide import QtGui
    win = FreeCADGui.getMainWindow()
    dialog = QtGui.QProgressDialog(message, translate("Metamold", "Cancel"), 0, 1, win)
    dialog.setWindowTitle(title)
    dialog.setWindowModality(QtCore.Qt.WindowModal)
    dialog.setMinimumDuration(0)
    dialog.setValue(0)
    QtGui.QApplication.processEvents()

    def step(done, total, label):
        dialog.setMaximum(max(total, 1))
        dialog.setValue(done)
        dialog.setLabelText(describe(label, done + 1, total))
        QtGui.QApplication.processEvents()
        return not dialog.wasCanceled()
    step.cancelled = dialog.wasCanceled
    try:
        with busy(message):
            yield step
    finally:
        dialog.close()


def recomputing(label, n, total):
    """The step text of a command that recomputes metamolds one by one."""
    return translate("Metamold", "Recomputing {0} ({1} of {2})").format(label, n, total)


def _doc_with(kind):
    """The active document when it holds an object of this Type, else None."""
    doc = FreeCAD.ActiveDocument
    if doc is None:
        return None
    from MetamoldWorkbench.objects.base import find
    return doc if find(doc, kind) else None


def _picked_points_on(names):
    """Points picked (Ctrl+click for several) on objects whose Name starts with ``names``;
    a facet selected without a point gives its centroid."""
    pts = []
    for sel in FreeCADGui.Selection.getSelectionEx():
        if not sel.Object.Name.startswith(names):
            continue
        picked = list(sel.PickedPoints)
        if picked:
            pts += [FreeCAD.Vector(p) for p in picked]
            continue
        for sub in sel.SubElementNames:
            if sub.startswith("Facet") and sub[5:].isdigit() and hasattr(sel.Object, "Mesh"):
                f = sel.Object.Mesh.Facets[int(sub[5:])]
                pts.append(sum((FreeCAD.Vector(*q) for q in f.Points), FreeCAD.Vector()) / 3)
    return pts


def _toward_viewer():
    """The unit direction from the model toward the viewer of the active 3D view."""
    try:
        d = FreeCADGui.ActiveDocument.ActiveView.getViewDirection()
    except Exception:
        return None
    d = FreeCAD.Vector(-d.x, -d.y, -d.z)
    if d.Length == 0:
        return None
    d.normalize()
    return d
