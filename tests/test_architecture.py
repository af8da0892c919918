"""The layout's rules: the import-linter contracts of pyproject.toml, no import cycle, sizes.

docs/architecture.md states the rules; these tests are what CI checks of them.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mirror_analysis", "sim_bullet", "analyses")
#: A module longer than this says in its docstring why it is one topic.
MAX_LINES = 500


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    sys.path.insert(0, str(ROOT))
    try:
        return grimp.build_graph(*PACKAGES, exclude_type_checking_imports=True)
    finally:
        sys.path.remove(str(ROOT))


def test_the_import_contracts_hold():
    """The contracts of ``[tool.importlinter]``: the layers and that no package has cycles.

    In a process of its own: import-linter configures logging, which the tests' log capture
    must not inherit.
    """
    code = (
        "import sys; from importlinter.cli import lint_imports; "
        "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "0 broken" in out.stdout


def _cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """Every strongly connected component of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(graph.find_modules_directly_imported_by(child)))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return found


def test_no_module_is_part_of_an_import_cycle(graph):
    """Lazy imports inside functions count: a cycle is a cycle wherever its import sits."""
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    g = grimp.ImportGraph()
    for name in ("a", "b", "c", "d"):
        g.add_module(name)
    g.add_import(importer="a", imported="b")
    g.add_import(importer="b", imported="c")
    g.add_import(importer="c", imported="a")
    g.add_import(importer="c", imported="d")
    assert _cycles(g) == [["a", "b", "c"]]


def test_no_mirror_analysis_module_imports_the_arena_or_pybullet(graph):
    for module in sorted(graph.modules):
        if module.startswith("mirror_analysis"):
            imported = graph.find_modules_directly_imported_by(module)
            assert not {m for m in imported if m.split(".")[0] in ("sim_bullet", "analyses")}


def test_long_modules_say_why(graph):
    """A module over MAX_LINES lines is one topic and its docstring says so ("one topic")."""
    long = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            text = path.read_text()
            if len(text.splitlines()) > MAX_LINES:
                doc = re.match(r'\s*(?:"""|\'\'\')(.*?)(?:"""|\'\'\')', text, re.S)
                if not doc or "one topic" not in doc.group(1):
                    long.append(f"{path.relative_to(ROOT)} ({len(text.splitlines())} lines)")
    assert long == []


def test_an_experiment_is_one_file_that_declares_its_section(tmp_path):
    """A new ``analyses/<name>.py`` with ``SECTION = (group, rank)`` joins the report."""
    from analyses.pipeline import PROBING, REPRODUCTION
    from analyses.sections import declared_sections

    assert declared_sections() == {"reproduction": REPRODUCTION, "probing": PROBING}
    (tmp_path / "second.py").write_text('SECTION = ("probing", 20)\n')
    (tmp_path / "first.py").write_text('"""A probe."""\n\nSECTION = ("probing", 10)\n')
    (tmp_path / "helper.py").write_text("VALUE = 1\n")
    assert declared_sections(tmp_path) == {"reproduction": (), "probing": ("first", "second")}
    (tmp_path / "clash.py").write_text('SECTION = ("probing", 10)\n')
    with pytest.raises(ValueError, match="same rank"):
        declared_sections(tmp_path)
    (tmp_path / "clash.py").write_text('SECTION = ("elsewhere", 30)\n')
    with pytest.raises(ValueError, match="expected"):
        declared_sections(tmp_path)
