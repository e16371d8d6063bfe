"""The workbench's translatable strings and its Qt .ts file (no FreeCAD import: runs anywhere).

Collected from the sources' syntax trees: every ``translate(context, "text")`` and
``QT_TRANSLATE_NOOP(context, "text")`` call with literal arguments, and the description of
every property in the objects' ``PROPERTIES`` tables (context ``App::Property``, as
objects.base passes them), the design parameters' descriptions, labels and tooltips of
core.params, and the texts of the task panels' ``Resources/ui/*.ui`` (their class names as
context, as Qt's loader looks them up). ``python -m MetamoldWorkbench.gui.translations`` (``make
translations``) rewrites ``Resources/translations/Metamold.ts`` for Qt Linguist; a test keeps
it in step with the sources.
"""
import ast
import os
import sys
from xml.sax.saxutils import escape

PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TS_PATH = os.path.join(os.path.dirname(PACKAGE), "Resources", "translations", "Metamold.ts")
SOURCES = ("gui", "objects")
CALLS = {"translate", "QT_TRANSLATE_NOOP", "translate_noop"}


def _name(func):
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return func.attr
    return None


def sources(package=PACKAGE):
    """The .py files under SOURCES (subpackages included), in a stable order."""
    out = []
    for sub in SOURCES:
        for dirpath, dirs, files in os.walk(os.path.join(package, sub)):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            out += [os.path.join(dirpath, f) for f in sorted(files) if f.endswith(".py")]
    return out


def collect(package=PACKAGE):
    """{context: [text, ...]} in first-seen order, without duplicates."""
    out = {}

    def add(ctx, text):
        lst = out.setdefault(ctx, [])
        if text not in lst:
            lst.append(text)
    for path in sources(package):
        with open(path) as fh:
            tree = ast.parse(fh.read(), path)
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and _name(node.func) in CALLS \
                    and len(node.args) >= 2 \
                    and all(isinstance(a, ast.Constant) and isinstance(a.value, str)
                            for a in node.args[:2]):
                add(node.args[0].value, node.args[1].value)
            elif isinstance(node, ast.Assign) and any(
                    isinstance(t, ast.Name) and t.id in ("PROPERTIES", "COMMON")
                    for t in node.targets) and isinstance(node.value, ast.Tuple):
                for row in node.value.elts:
                    if isinstance(row, ast.Tuple) and len(row.elts) >= 4 and \
                            isinstance(row.elts[3], ast.Constant):
                        add("App::Property", row.elts[3].value)
    # the design parameters' texts (core.params): property descriptions, panel labels and
    # tooltips
    sys.path.insert(0, os.path.dirname(package))
    try:
        from MetamoldWorkbench.core import params
    finally:
        sys.path.pop(0)
    for p in params.PARAMS:
        if p.prop:
            add("App::Property", params.property_doc(p))
        if p.panel:
            add("Metamold", p.panel[0])
            add("Metamold", p.help)
    for ctx, text in ui_strings(os.path.join(os.path.dirname(package), "Resources", "ui")):
        add(ctx, text)
    return out


def ui_strings(folder):
    """(context, text) of every translatable <string> in the .ui files of ``folder``."""
    import xml.etree.ElementTree as ET
    out = []
    for name in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        if name.endswith(".ui"):
            root = ET.parse(os.path.join(folder, name)).getroot()
            ctx = root.findtext("class") or os.path.splitext(name)[0]
            out += [(ctx, el.text) for el in root.iter("string")
                    if el.text and el.get("notr") != "true"]
    return out


def ts_text(strings):
    """A Qt Linguist .ts document (source language English, no translations yet)."""
    L = ['<?xml version="1.0" encoding="utf-8"?>', "<!DOCTYPE TS>",
         '<TS version="2.1">']
    for ctx in sorted(strings):
        L += ["<context>", f"    <name>{escape(ctx)}</name>"]
        for text in strings[ctx]:
            L += ["    <message>", f"        <source>{escape(text)}</source>",
                  '        <translation type="unfinished"></translation>', "    </message>"]
        L.append("</context>")
    L += ["</TS>", ""]
    return "\n".join(L)


def main():
    text = ts_text(collect())
    os.makedirs(os.path.dirname(TS_PATH), exist_ok=True)
    with open(TS_PATH, "w") as fh:
        fh.write(text)
    n = sum(len(v) for v in collect().values())
    sys.stdout.write(f"translations: {n} strings in {TS_PATH}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
