"""Import direction of the three packages: ``blocks`` (framework) <- ``models`` (subsystems) <-
``tpf_sci`` (application), and of the groups inside ``tpf_sci`` along the data path (`GROUPS`).
Every import statement is read from the source (module level and inside functions alike), so a
lazy import cannot hide a wrong-way dependency. Inside ``tpf_sci`` an import under
``if TYPE_CHECKING:`` is exempt (it never runs: annotations only)."""

import ast
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Packages each package must never import.
FORBIDDEN = {"blocks": {"models", "tpf_sci"}, "models": {"tpf_sci"}}
#: The groups of ``tpf_sci`` in data-path order: each imports only its own group and earlier
#: ones (the top-level modules are the first group).
GROUPS = ("", "design", "structure", "optics", "model", "analysis", "studies", "cli")


def _type_checking_only(node: ast.AST) -> bool:
    """An ``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``) block."""
    if not isinstance(node, ast.If):
        return False
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _nodes(tree: ast.AST, skip_type_checking: bool):
    """Every node of ``tree``, without the bodies of ``if TYPE_CHECKING:`` when asked."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        if skip_type_checking and _type_checking_only(node):
            stack.extend(node.orelse)
            continue
        stack.extend(ast.iter_child_nodes(node))


def imported_modules(path: Path, skip_type_checking: bool = False) -> set[tuple[int, str]]:
    """``(line, dotted module)`` of every absolute import in a source file."""
    found = set()
    for node in _nodes(ast.parse(path.read_text(), str(path)), skip_type_checking):
        if isinstance(node, ast.Import):
            found |= {(node.lineno, alias.name) for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add((node.lineno, node.module))
    return found


def imported_packages(path: Path) -> set[tuple[int, str]]:
    """``(line, top-level package)`` of every absolute import in a source file."""
    return {(line, module.split(".")[0]) for line, module in imported_modules(path)}


def module_graph(package: str, skip_type_checking: bool = False) -> nx.DiGraph:
    """Module -> imported module, within one package (package ``__init__`` files left out)."""
    graph = nx.DiGraph()
    for path in (ROOT / package).rglob("*.py"):
        if path.name != "__init__.py":
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            for _, module in imported_modules(path, skip_type_checking):
                if module.split(".")[0] == package and module != package:
                    graph.add_edge(name, module)
    return graph


def wrong_way_imports(package: str) -> list[str]:
    """``path:line imports pkg`` for every import of a forbidden package from ``package``."""
    return [
        f"{path.relative_to(ROOT)}:{line} imports {pkg}"
        for path in sorted((ROOT / package).rglob("*.py"))
        for line, pkg in sorted(imported_packages(path))
        if pkg in FORBIDDEN[package]
    ]


def group_of(module: str) -> int:
    """Rank in `GROUPS` of a dotted ``tpf_sci`` module (top-level modules: 0)."""
    parts = module.split(".")
    return GROUPS.index(parts[1]) if len(parts) > 1 and parts[1] in GROUPS[1:] else 0


def upward_group_imports() -> list[str]:
    """``path:line: group <- imported group`` for every ``tpf_sci`` import of a later group."""
    out = []
    for path in sorted((ROOT / "tpf_sci").rglob("*.py")):
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        for line, module in sorted(imported_modules(path, skip_type_checking=True)):
            if module.startswith("tpf_sci.") and group_of(module) > group_of(name):
                out.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    return out


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_never_imports_upward(package):
    assert wrong_way_imports(package) == []


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_import_cycle_within_package(package):
    assert list(nx.simple_cycles(module_graph(package))) == []


def test_tpf_sci_groups_import_only_down_the_data_path():
    assert upward_group_imports() == []


def test_no_import_cycle_within_tpf_sci():
    assert list(nx.simple_cycles(module_graph("tpf_sci", skip_type_checking=True))) == []


def test_the_group_check_ranks_modules_and_exempts_type_checking(tmp_path):
    assert [group_of(m) for m in ("tpf_sci.wiring", "tpf_sci.design.vector", "tpf_sci.cli")] == [
        0,
        1,
        7,
    ]
    src = tmp_path / "m.py"
    src.write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import tpf_sci.cli\n"
        "else:\n    import tpf_sci.model\n"
    )
    assert imported_modules(src, skip_type_checking=True) == {(1, "typing"), (5, "tpf_sci.model")}
    assert (3, "tpf_sci.cli") in imported_modules(src)


def test_the_check_sees_lazy_and_dotted_imports(tmp_path):
    """The reader catches an import inside a function and a dotted ``import a.b``."""
    src = tmp_path / "m.py"
    src.write_text("import numpy\n\ndef f():\n    from tpf_sci.x import X\n    import models.a\n")
    assert imported_packages(src) == {(1, "numpy"), (4, "tpf_sci"), (5, "models")}
