"""Every user-visible string of the GUI layer is in Resources/translations/Metamold.ts."""
import ast
import os

from MetamoldWorkbench.gui import translations as tr


def test_ts_file_is_up_to_date_with_the_sources():
    with open(tr.TS_PATH) as fh:
        committed = fh.read()
    assert committed == tr.ts_text(tr.collect()), \
        "Resources/translations/Metamold.ts is stale: run 'make translations'"


def test_panel_labels_commands_and_property_docs_are_collected():
    s = tr.collect()
    assert "Candidate directions" in s["Metamold"]            # a Design panel label
    assert "Design mold..." in s["Metamold_Design"]           # a command's menu text
    assert "Channel diameter" in s["App::Property"]           # a Vent property's description
    assert sum(len(v) for v in s.values()) >= 60


def test_panel_labels_go_through_translate():
    """No QLabel / addRow / QPushButton in the GUI takes a bare string literal."""
    paths = [p for p in tr.sources() if os.sep + "gui" + os.sep in p]
    assert any(p.endswith(os.path.join("commands", "design.py")) for p in paths)
    bare = []
    for path in paths:
        for node in ast.walk(ast.parse(open(path).read())):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(
                    node.func, "id", "")) in (
                    "QLabel", "QPushButton", "addRow", "setWindowTitle") and node.args:
                a = node.args[0]
                if isinstance(a, ast.Constant) and isinstance(a.value, str) and a.value.strip():
                    bare.append((os.path.basename(path), node.lineno, a.value))
    assert bare == []
