"""The package graph flows one way: jflex never imports tuning, and no import cycle runs through
jflex/ and tuning/, counting imports inside functions, nor between jflex's subpackages. jflex/
holds its public face and subpackages by purpose. No function is longer than 80 lines."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("jflex", "tuning")


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the packages."""
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def _targets(node, module: str, is_pkg: bool, known: set[str]) -> list[str]:
    """The package modules an import statement names (``from X import m`` names X.m when m is a
    module, else X), relative imports resolved."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            parent = module.split(".") if is_pkg else module.split(".")[:-1]
            parent = parent[:len(parent) - node.level + 1]
            base = ".".join(parent + ([base] if base else []))
        names = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
    out = []
    for name in names:
        while name and name not in known:       # import a.b.c of a module a.b
            name = name.rpartition(".")[0]
        if name:
            out.append(name)
    return out


def import_graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    graph = {}
    for name, f in mods.items():
        tree = ast.parse(f.read_text())
        edges = set()
        for node in ast.walk(tree):        # every import, at the top or inside a function
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges.update(_targets(node, name, f.name == "__init__.py", known))
        graph[name] = edges - {name}
    return graph


def _cycle(graph):
    """One import cycle as a list of modules, or None."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == "open":
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = "done"
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_graph_is_read():
    """The walker sees the edges that are known to exist (so the tests below can fail)."""
    g = import_graph()
    assert "jflex.plant._plant" in g["jflex.plant._linear"]
    assert "jflex" in g["tuning._problem"]
    assert "jflex.plant._beam" in g["jflex.configuration._config"]          # an import inside a function counts
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_jflex_never_imports_tuning():
    bad = {(m, t) for m, ts in import_graph().items() if m.startswith("jflex") for t in ts if t.startswith("tuning")}
    assert not bad


def test_the_import_graph_has_no_cycle():
    assert _cycle(import_graph()) is None


def _subpackage(module: str) -> str:
    """The part of jflex a module belongs to: its subpackage (``jflex.plant`` for
    ``jflex.plant._linear``), else the module itself (``jflex.schema``, ``jflex`` for the face)."""
    parts = module.split(".")
    return ".".join(parts[:2])


def subpackage_graph() -> dict[str, set[str]]:
    """jflex's import graph with each subpackage made one node (edges inside one dropped)."""
    graph = {}
    for m, ts in import_graph().items():
        if m.startswith("jflex"):
            node = _subpackage(m)
            graph.setdefault(node, set()).update(_subpackage(t) for t in ts if t.startswith("jflex"))
    return {n: ts - {n} for n, ts in graph.items()}


def test_the_subpackages_import_one_way():
    """No cycle runs between jflex's subpackages (and its top-level modules): each layer only
    imports those below it."""
    g = subpackage_graph()
    assert "jflex.plant" in g["jflex.synthesis"] and "jflex.io" in g["jflex.runs"]      # the graph is read
    assert _cycle(g) is None


def test_the_base_layers_import_nothing_above_them():
    """The files and the numerics import nothing else of jflex; the plant only the numerics."""
    g = subpackage_graph()
    assert g["jflex.io"] == set() and g["jflex.numerics"] == set() and g["jflex.schema"] == set()
    assert g["jflex.plant"] == {"jflex.numerics"}


def test_jflex_holds_its_face_and_subpackages():
    """At most 8 files beside the subpackages, and each subpackage says what it holds."""
    top = ROOT / "jflex"
    files = sorted(f.name for f in top.glob("*.py"))
    assert len(files) <= 8, files
    for sub in (d for d in top.iterdir() if d.is_dir() and not d.name.startswith("__")):
        init = sub / "__init__.py"
        assert init.exists() and ast.get_docstring(ast.parse(init.read_text())), sub.name


def test_tuning_uses_only_the_public_api_of_jflex():
    private = {(m, t) for m, ts in import_graph().items() if m.startswith("tuning") for t in ts
               if t.startswith("jflex") and any(p.startswith("_") for p in t.split("."))}
    assert not private


def _benchmark_imports() -> dict[str, set[str]]:
    """Benchmark file -> the jflex and tuning modules it imports (at the top or in a function)."""
    known = set(_modules())
    out = {}
    for f in sorted((ROOT / "benchmarks").glob("*.py")):
        nodes = [n for n in ast.walk(ast.parse(f.read_text())) if isinstance(n, (ast.Import, ast.ImportFrom))]
        out[f.name] = {t for n in nodes for t in _targets(n, f"benchmarks.{f.stem}", False, known)}
    return out


def test_no_benchmark_imports_a_private_module():
    """The benchmarks reach jflex and tuning through their public faces and ``internal``;
    `against_previous.py` reads an earlier revision's modules by name, which no import names."""
    imports = _benchmark_imports()
    assert "jflex.internal" in imports["roofline.py"]          # the walker sees them
    private = {(f, t) for f, ts in imports.items() for t in ts if any(p.startswith("_") for p in t.split("."))}
    assert not private


def test_no_command_imports_another():
    cmds = {m for m in import_graph() if m.startswith("jflex.cli.") and not m.split(".")[-1].startswith("_")}
    cmds.add("tuning.cli")
    crossed = {(m, t) for m in cmds for t in import_graph()[m] if t in cmds}
    assert not crossed


def test_no_function_is_longer_than_80_lines():
    long = []
    for f in _modules().values():
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > 80:
                long.append(f"{f.relative_to(ROOT)}:{node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert not long


def _mapped_modules() -> set[str]:
    """The modules docs/method.md's map lists: the first cell of each row of its module table,
    backticked paths, a name without a folder in the folder of the cell's first path."""
    text = (ROOT / "docs" / "method.md").read_text()
    table = text.split("| module | holds |", 1)[1].split("\n\n", 1)[0]
    listed = set()
    for row in table.splitlines()[2:]:
        names = row.split("|")[1].split("`")[1::2]
        folder = names[0].rsplit("/", 1)[0] + "/"
        listed |= {n if "/" in n else folder + n for n in names if n.endswith(".py")}
    return listed


def test_the_method_map_lists_every_module():
    modules = {str(p.relative_to(ROOT)) for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    listed = _mapped_modules()
    assert not modules - listed, f"modules missing from docs/method.md's map: {sorted(modules - listed)}"
    assert not listed - modules, f"docs/method.md's map lists modules that do not exist: {sorted(listed - modules)}"


def test_the_config_dict_is_read_only_in_the_configuration_package():
    """The raw config enters at the boundary: outside jflex/configuration/, code reads the
    `jflex.Config`'s typed sections (``cfg.simulation.dt``), never the dict by its keys
    (``cfg[…]``, ``cfg.get(…)``, ``res.config[…]``); a plug-in's code reads its own table
    (``cfg.table("tuning")``)."""
    import re

    read = re.compile(r"\b(cfg|config)(\[|\.get\()")
    found = []
    for f in _modules().values():
        rel = f.relative_to(ROOT).as_posix()
        if rel.startswith("jflex/configuration/"):
            continue
        for i, line in enumerate(f.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            if read.search(code) and '"""' not in code and "``" not in code:
                found.append(f"{rel}:{i}: {line.strip()}")
    assert not found, "config read by its keys outside the configuration package:\n" + "\n".join(found)
