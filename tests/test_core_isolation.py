"""The engine must not import FreeCAD, PySide or Part (it runs in its own process)."""
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORE = os.path.join(ROOT, "MetamoldWorkbench", "core")
FORBIDDEN = ("FreeCAD", "FreeCADGui", "Part", "Mesh", "PySide", "PySide2", "PySide6")


def test_no_forbidden_import_statement():
    pat = re.compile(r"^\s*(?:import|from)\s+(" + "|".join(FORBIDDEN) + r")\b", re.M)
    bad = []
    for dirpath, _, files in os.walk(CORE):
        for f in files:
            if f.endswith(".py"):
                with open(os.path.join(dirpath, f)) as fh:
                    if pat.search(fh.read()):
                        bad.append(f)
    assert bad == []


def test_importing_every_core_module_loads_none_of_them():
    mods = sorted(os.path.relpath(os.path.join(d, f), CORE)[:-3].replace(os.sep, ".")
                  .replace(".__init__", "").replace("__init__", "")
                  for d, _, files in os.walk(CORE) for f in files if f.endswith(".py"))
    mods = [m for m in mods if m]
    assert len(mods) >= 30
    code = ("import sys, importlib\n"
            f"for m in {mods!r}: importlib.import_module('MetamoldWorkbench.core.' + m)\n"
            f"bad = [m for m in {FORBIDDEN!r} if m in sys.modules]\n"
            "print(bad)\nsys.exit(1 if bad else 0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": ROOT})
    assert r.returncode == 0, r.stdout + r.stderr


def _module_graph():
    """{module: {modules it imports}} over every module of the package, counting imports
    inside functions too (a lazy import still ties the two modules together)."""
    import ast
    pkg_root = os.path.join(ROOT, "MetamoldWorkbench")
    mods = {}
    for dirpath, dirs, files in os.walk(pkg_root):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for f in files:
            if f.endswith(".py"):
                rel = os.path.relpath(os.path.join(dirpath, f), ROOT)[:-3].replace(os.sep, ".")
                mods[rel[:-len(".__init__")] if rel.endswith(".__init__") else rel] = \
                    os.path.join(dirpath, f)
    graph = {m: set() for m in mods}
    for m, path in mods.items():
        is_pkg = path.endswith("__init__.py")
        package = m if is_pkg else m.rsplit(".", 1)[0]
        with open(path) as fh:
            tree = ast.parse(fh.read())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - node.level + 1]
                    src = ".".join(base + ([node.module] if node.module else []))
                else:
                    src = node.module or ""
                targets = [f"{src}.{a.name}" if f"{src}.{a.name}" in mods else src
                           for a in node.names]
            else:
                continue
            for t in targets:
                while t and t not in mods and "." in t:
                    t = t.rsplit(".", 1)[0]
                if t in mods and t != m and not m.startswith(t + "."):
                    graph[m].add(t)
    return graph


def test_no_import_cycle_in_the_package():
    """Data and dependencies flow one way (docs/architecture.md): no module reaches itself
    through the modules it imports, a package's own __init__ re-exports aside."""
    import networkx as nx
    G = nx.DiGraph()
    for m, deps in _module_graph().items():
        G.add_node(m)
        G.add_edges_from((m, d) for d in deps)
    cycles = list(nx.simple_cycles(G))
    assert cycles == [], cycles[:5]


def test_core_imports_nothing_of_the_freecad_layer():
    bad = {m: sorted(d for d in deps if not d.startswith("MetamoldWorkbench.core"))
           for m, deps in _module_graph().items() if m.startswith("MetamoldWorkbench.core")}
    assert {m: d for m, d in bad.items() if d} == {}
