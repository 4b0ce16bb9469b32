"""The repository stands alone and keeps its shape: no reference outside it, small modules, no
import cycle.

These are checks of the source tree, not of the physics. Each reads the files as they are
(git's list of tracked files where git is there, else a walk of the folders), so they fail on
the change that breaks the rule, whoever makes it.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the folders a clone must be able to live with on their own (README.md beside them)
FOLDERS = ("docs", "workbench", "tests", "experiments", "estimators", "tire_models", "benchmarks")
#: what a reference out of the repository looks like (the folder beside it where the project was specified, and
#: the developers' own checkout: session 41's probe found a doc pointing at it)
OUTSIDE = ("../" + "shared", "shared" + "/spec", "/" + "work/")   # split, so that this file does not match itself
#: the Brief's size limit for a module
MAX_LINES = 600
CODE_PACKAGES = ("workbench", "estimators", "tire_models")
TEXT_SUFFIXES = {".py", ".md", ".toml", ".csv", ".txt", ".cfg", ".ini", ".json", ".yml", ".yaml", ""}


def tracked_files() -> list[Path]:
    """The tracked files under FOLDERS and README.md (git ls-files), or every file there without git."""
    try:
        out = subprocess.run(["git", "ls-files", "README.md", "Makefile", "pyproject.toml", *FOLDERS], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout
        files = [ROOT / line for line in out.splitlines() if line]
    except (OSError, subprocess.CalledProcessError):
        files = [ROOT / "README.md"] + [p for f in FOLDERS for p in (ROOT / f).rglob("*") if p.is_file()]
    return [p for p in files if p.is_file() and "__pycache__" not in p.parts]


def test_no_file_refers_outside_the_repository():
    """No tracked file mentions the project's outside folder (the strings of OUTSIDE): the contracts
    are docs/case-format.md, docs/interface.md and docs/physics.md, the data a test needs ship in
    experiments/ and tests/data/. (This file is left out: it names what it looks for.)"""
    me = Path(__file__).resolve()
    hits = []
    for path in tracked_files():
        if path.resolve() == me or path.suffix not in TEXT_SUFFIXES:
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if any(s in line for s in OUTSIDE):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not hits, "references outside the repository:\n" + "\n".join(hits)


def test_the_contracts_are_in_the_repository():
    """The three documents the code cites by name exist and are not empty."""
    for name in ("case-format.md", "interface.md", "physics.md"):
        path = ROOT / "docs" / name
        assert path.is_file() and len(path.read_text(encoding="utf-8")) > 1000, path


def python_modules(packages=CODE_PACKAGES) -> list[Path]:
    return sorted(p for pkg in packages for p in (ROOT / pkg).rglob("*.py") if "__pycache__" not in p.parts)


def test_no_module_is_over_the_size_limit():
    """Every module of the three packages has at most MAX_LINES lines (the Brief's limit)."""
    long = {str(p.relative_to(ROOT)): n for p in python_modules()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def module_imports(path: Path, known: set[str]) -> set[str]:
    """The workbench modules that ``path`` imports at module level (not inside functions: those run
    only when called, after every module has loaded, and cannot make an import cycle).

    ``from a.b import c`` counts as an import of ``a.b.c`` where that is a module, else of ``a.b``;
    relative imports are resolved against the module's package. Importing ``a.b.c`` also runs
    ``a`` and ``a.b`` (their ``__init__``), so those are edges too.
    """
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    targets: set[str] = set()

    def add(mod: str) -> None:
        parts = mod.split(".")
        for k in range(1, len(parts) + 1):
            prefix = ".".join(parts[:k])
            if prefix in known and prefix != name:
                targets.add(prefix)

    def visit(node) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                continue
            if isinstance(child, ast.Import):
                for alias in child.names:
                    add(alias.name)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[:len(base) - (child.level - 1)] if child.level > 1 else base
                    mod = ".".join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                add(mod)
                for alias in child.names:
                    if f"{mod}.{alias.name}" in known:
                        add(f"{mod}.{alias.name}")
            else:
                visit(child)   # imports under if/try at module level, and in class bodies, run on import

    visit(tree)
    return targets


def import_graph(packages=("workbench",)) -> dict[str, set[str]]:
    paths = python_modules(packages)
    known = {module_name(p) for p in paths}
    return {module_name(p): module_imports(p, known) for p in paths}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the directed graph as a list of nodes (first repeated at the end), or None.

    Depth-first search with three colours: an edge to a node still on the stack closes a cycle.
    """
    white, grey, black = 0, 1, 2
    colour = dict.fromkeys(graph, white)
    stack: list[str] = []

    def dfs(u: str) -> list[str] | None:
        colour[u] = grey
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if colour.get(v, black) == grey:
                return stack[stack.index(v):] + [v]
            if colour.get(v) == white:
                found = dfs(v)
                if found:
                    return found
        stack.pop()
        colour[u] = black
        return None

    for node in sorted(graph):
        if colour[node] == white:
            found = dfs(node)
            if found:
                return found
    return None


def test_cycle_finder_finds_a_planted_cycle():
    """The checker itself: a known three-node cycle is found, a DAG with a diamond is not one."""
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"d"}, "c": {"d"}, "d": set()}) is None


def test_import_parser_sees_module_level_imports_only(tmp_path, monkeypatch):
    """``from x import y`` where y is a module, relative imports and the packages they pass through
    are edges; an import inside a function is not."""
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    for f in ("__init__.py", "sub/__init__.py", "sub/a.py", "b.py"):
        (pkg / f).write_text("")
    (pkg / "sub" / "a.py").write_text("from .. import b\nfrom pkg.sub import a as _\n\ndef f():\n    import pkg.x\n")
    known = {"pkg", "pkg.sub", "pkg.sub.a", "pkg.b"}
    assert module_imports(pkg / "sub" / "a.py", known) == {"pkg", "pkg.b", "pkg.sub"}


def test_no_import_cycle_among_workbench_modules():
    """The module-level imports of workbench/ form no cycle (a cycle makes the import order matter
    and was the case.py <-> case_loader.py circle the layout removed)."""
    graph = import_graph()
    assert len(graph) > 20                      # the walk found the package
    assert "workbench.cases.case" in graph["workbench.cases.loader"]
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize("package", ["workbench"])
def test_every_module_says_what_it_owns(package):
    """Every module of the package has a docstring (what it owns is the first thing a reader needs)."""
    missing = [str(p.relative_to(ROOT)) for p in python_modules((package,))
               if p.stat().st_size and ast.get_docstring(ast.parse(p.read_text(encoding="utf-8"))) is None]
    assert not missing, f"modules without a docstring: {missing}"


def test_interface_doc_names_every_command_and_option():
    """docs/interface.md has a section ``## workbench NAME`` for every subcommand the parser offers, and
    that section names every one of its options: the contract cannot fall behind the CLI unnoticed.
    Reference: the parser itself (workbench.cli.build_parser), not a list written here."""
    import argparse
    import re

    from workbench.cli import build_parser

    text = (ROOT / "docs" / "interface.md").read_text(encoding="utf-8")
    sections = {m.group(1): m.start() for m in re.finditer(r"^## workbench ([\w-]+)", text, re.M)}
    ends = sorted(sections.values()) + [len(text)]
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, parser in sub.choices.items():
        if name not in sections:
            missing.append(f"no section for `workbench {name}`")
            continue
        start = sections[name]
        body = text[start:ends[ends.index(start) + 1]]
        for action in parser._actions:
            for opt in action.option_strings:
                if opt.startswith("--") and opt != "--help" and opt not in body:
                    missing.append(f"`workbench {name}`: {opt} not described")
    assert not missing, "\n".join(missing)


def test_shipped_synth_outputs_name_their_source_as_it_is():
    """Each shipped `workbench synth` output's truth.json records the sha256 of the case it was made
    from (its provenance). Session 33's probes found two whose source had been edited since (comments
    only), so the record named a file that no longer exists: made again, and checked here. Reference:
    the sha256 of the source file's bytes, as the loader computes a case's."""
    import hashlib
    import json

    root = Path(__file__).resolve().parents[1]
    found = sorted((root / "experiments").rglob("*.truth.json"))
    assert found
    for truth in found:
        data = json.loads(truth.read_text())
        source = root / data["source_case"]
        assert hashlib.sha256(source.read_bytes()).hexdigest() == data["source_case_sha256"], truth.name


def test_make_experiments_resumes_every_study_it_runs():
    """Session 34's probe: the Makefile's `experiments` target says its studies resume, but its `validate`
    and `coverage` lines had no --resume, and both refuse a folder holding finished tasks without it: a
    second `make experiments` (after an interruption) stopped at validate, exit 2. Every line of the
    target that runs a study command with a --resume option now passes it (the effects study resumes by
    itself: it has no such option)."""
    import re

    text = (ROOT / "Makefile").read_text()
    body = text.split("\nexperiments:", 1)[1].split("\n\n", 1)[0]
    for command in ("run", "validate", "coverage", "mismatch-study"):
        lines = [ln for ln in body.splitlines() if re.search(rf"workbench {command}\b", ln)]
        assert lines and all("--resume" in ln for ln in lines), (command, lines)
