"""The package's import graph has no cycle, between modules or between packages (issue 13).

Every ``import`` counts, at module level or inside a function: an import
moved into a function to dodge a cycle is still a cycle (a layer that points
up). Nodes: every module of ``wtftc``; a package node is a subpackage
(``wtftc.lpv``, ``wtftc.control``, ...) or a top-level module
(``wtftc.cache``, ``wtftc.config``, ...). The graph is read from the sources
with :mod:`ast`, so nothing is imported and the test takes well under a
second.
"""

from __future__ import annotations

import ast
from pathlib import Path

import wtftc

PKG = Path(wtftc.__file__).parent

#: Module edges that still point up, each with its reason; the package test leaves exactly these
#: out, and :func:`test_the_known_upward_edges_still_exist` fails once one is gone (then delete it
#: here).
KNOWN_UPWARD: dict = {}  # none: the run-time sampling is stored in the controller file (issue 13)


def _modules(root: Path = PKG) -> dict[str, Path]:
    out = {}
    for p in sorted(root.rglob("*.py")):
        parts = list(p.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def import_graph(root: Path = PKG) -> dict[str, set[str]]:
    """Module -> the package modules it imports (``from a import b`` counts ``a.b`` when that is a
    module, else ``a``). The root package ``wtftc`` (its ``__init__`` only sets the version and
    lazy names) is left out as a target."""
    mods = _modules(root)

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            for t in targets:
                if t.split(".")[0] != root.name:
                    continue
                r = resolve(t)
                if r is not None and r != mod and r != root.name:
                    graph[mod].add(r)
    return graph


def package_of(mod: str) -> str:
    """``wtftc.lpv.model`` -> ``wtftc.lpv``; ``wtftc.cache`` -> ``wtftc.cache``."""
    parts = mod.split(".")
    return ".".join(parts[:2])


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for m, deps in graph.items():
        pm = package_of(m)
        out.setdefault(pm, set())
        out[pm] |= {package_of(d) for d in deps if package_of(d) != pm}
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one node (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def test_the_cycle_finder_finds_a_planted_cycle_and_a_relative_import(tmp_path):
    pkg = tmp_path / "wtftc"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from wtftc.sub import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from .. import a\n")
    (pkg / "c.py").write_text("import wtftc.a\n")
    g = import_graph(pkg)
    assert g["wtftc.a"] == {"wtftc.sub.b"} and g["wtftc.sub.b"] == {"wtftc.a"}
    assert cycles(g) == [["wtftc.a", "wtftc.sub.b"]]
    assert cycles(package_graph(g)) == [["wtftc.a", "wtftc.sub"]]


def test_no_module_import_cycle():
    found = cycles(import_graph())
    assert not found, "module import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_the_known_upward_edges_still_exist():
    g = import_graph()
    gone = [f"{a} -> {b}" for a, b in KNOWN_UPWARD if b not in g[a]]
    assert not gone, f"fixed, remove from KNOWN_UPWARD: {gone}"


def test_no_package_import_cycle():
    g = import_graph()
    for a, b in KNOWN_UPWARD:
        g[a].discard(b)
    found = cycles(package_graph(g))
    assert not found, "package import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)
