"""The rooms' import order (issue 21, deliverable 1), read from the code with ``ast``.

Every import of every module of ``pinhop`` counts, including imports inside functions; imports
under ``if TYPE_CHECKING:`` are not edges (they never run) and are listed in
:data:`TYPE_CHECKING_IMPORTS`. ``import a.b.c`` (and ``from a.b.c import x``) imports ``a`` and
``a.b`` too; an import of the importing module's own ancestor package is no edge (it has run
already). A package's ``__init__`` belongs to its room.

A room imports only rooms before it in :data:`ORDER`; ``plan`` never imports ``sim``; ``paper``
(the paper's reproduction) may import the rooms up to ``control`` and ``viz``, and nothing else
in ``pinhop`` imports ``paper``. No module imports itself through a circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "pinhop"

ORDER = (
    "errors",
    "world",
    "robot",
    "contact/laws",
    "compiled",
    "contact/pinned",
    "push",
    "pinhop",  # the package's __init__: the public names of the rooms before it
    "sim",
    "viz",
    "plan",
    "control",
    "gait",
    "campaign",
    "cli",
)
PAPER_MAY_IMPORT = ORDER[: ORDER.index("control") + 1]

ROOMS = {  # module or package (prefix) -> room; the longest prefix wins
    "pinhop": "pinhop",
    "pinhop.errors": "errors",
    "pinhop.world": "world",
    "pinhop.robot": "robot",
    "pinhop.contact": "contact/laws",
    "pinhop.contact.laws": "contact/laws",
    "pinhop.contact.pinned": "contact/pinned",
    "pinhop.compiled": "compiled",
    "pinhop.push": "push",
    "pinhop.sim": "sim",
    "pinhop.mujoco_plant": "sim",  # re-exports pinhop.sim.mujoco (the README documents it)
    "pinhop.viz": "viz",
    "pinhop.plan": "plan",
    "pinhop.control": "control",
    "pinhop.control.qp": "control",  # the stance QP, not yet in control/
    "pinhop.gait": "gait",
    "pinhop.campaign": "campaign",
    "pinhop.cli": "cli",
    "pinhop.__main__": "cli",
    "pinhop.paper": "paper",
}

TYPE_CHECKING_IMPORTS = {
    ("pinhop.control.qp.proxqp", "pinhop.control.qp.solver"),
    ("pinhop.cli", "pinhop.plan"),
    ("pinhop.errors", "pinhop.plan"),
    ("pinhop.errors", "pinhop.plan.command"),
    ("pinhop.cli", "pinhop.sim"),
    ("pinhop.cli", "pinhop.sim.trajectory"),
}
"""(module, imported module) of the imports under ``if TYPE_CHECKING:`` (no edges)."""


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(name: str, path: Path) -> tuple[set[str], set[str]]:
    """(imported modules, imported modules under TYPE_CHECKING) of one module."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    found: set[str] = set()
    guarded: set[str] = set()

    def visit(node: ast.AST, into: set[str]) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _type_checking(child):
                for grandchild in child.body:
                    visit_one(grandchild, guarded)
                for grandchild in child.orelse:
                    visit_one(grandchild, into)
            else:
                visit_one(child, into)

    def visit_one(node: ast.AST, into: set[str]) -> None:
        if isinstance(node, ast.Import):
            into.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            into.add(module)
            into.update(f"{module}.{a.name}" for a in node.names)  # submodules, if any
        visit(node, into)

    visit(ast.parse(path.read_text()), found)
    return found, guarded


def _closure(target: str, modules: dict[str, Path]) -> set[str]:
    """The modules an import of ``target`` runs: it and its ancestor packages (only those that
    are modules of pinhop)."""
    parts = target.split(".")
    return {".".join(parts[:k]) for k in range(1, len(parts) + 1)} & set(modules)


def _room(module: str) -> str:
    prefixes = [p for p in ROOMS if module == p or module.startswith(p + ".")]
    if not prefixes:
        raise AssertionError(f"{module} has no room: add it to ROOMS")
    return ROOMS[max(prefixes, key=len)]


def _graph() -> tuple[dict[str, set[str]], set[tuple[str, str]]]:
    modules = _modules()
    graph: dict[str, set[str]] = {}
    type_checking: set[tuple[str, str]] = set()
    for name, path in modules.items():
        found, guarded = _imports(name, path)
        ancestors = _closure(name, modules) - {name}
        targets: set[str] = set()
        for target in found:
            targets |= _closure(target, modules)
        graph[name] = targets - ancestors - {name}
        for target in guarded:
            type_checking |= {(name, t) for t in _closure(target, modules) - ancestors - {name}}
    return graph, type_checking


def _violation(source: str, target: str) -> str | None:
    a, b = _room(source), _room(target)
    if b == "paper" and a != "paper":
        return f"{source} ({a}) imports the paper's {target}: nothing in pinhop imports paper"
    if a == "paper":
        if b != "paper" and b not in PAPER_MAY_IMPORT and b != "viz":
            return f"{source} (paper) imports {target} ({b}): paper imports rooms up to control"
        return None
    if a == b:
        return None
    if a == "plan" and b == "sim":
        return f"{source} (plan) imports {target} (sim): plan never imports sim"
    if ORDER.index(b) > ORDER.index(a):
        return f"{source} ({a}) imports {target} ({b}), a room after its own"
    return None


def _violations() -> dict[tuple[str, str], str]:
    graph, _ = _graph()
    out = {}
    for source, targets in graph.items():
        for target in targets:
            why = _violation(source, target)
            if why:
                out[(source, target)] = why
    return out


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return out


def test_every_module_has_a_room():
    for name in _modules():
        _room(name)


def test_no_import_circles():
    graph, _ = _graph()
    cycles = _cycles(graph)
    assert not cycles, "import circles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_imports_follow_the_room_order():
    found = _violations()
    assert not found, "imports against the room order:\n" + "\n".join(sorted(found.values()))


def test_type_checking_imports_are_listed():
    _, type_checking = _graph()
    assert type_checking == TYPE_CHECKING_IMPORTS, sorted(type_checking ^ TYPE_CHECKING_IMPORTS)


def test_the_reader_sees_imports_inside_functions(tmp_path):
    source = tmp_path / "m.py"
    source.write_text(
        "import a.b.c\nfrom typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import t\n"
        "def f():\n    from d.e import g\n    import h\n"
    )
    found, guarded = _imports("pkg.m", source)
    assert {"a.b.c", "d.e", "d.e.g", "h"} <= found and "t" not in found
    assert guarded == {"t"}
    assert _closure("pinhop.plan.solve", {"pinhop": Path(), "pinhop.plan": Path()}) == {
        "pinhop",
        "pinhop.plan",
    }


LONGEST = 500
LONGEST_PAPER = 600  # the paper's room, where a split would hurt the reading
LONG_PENDING = {
    "pinhop/plan/replan.py": "plan/ is issue 25's (the issue: replan split by problem)",
}
"""Modules still over the limit, each with who splits it."""


def test_modules_are_short():
    long = {}
    for name, path in _modules().items():
        lines = len(path.read_text().splitlines())
        limit = LONGEST_PAPER if _room(name) == "paper" else LONGEST
        key = str(path.relative_to(PACKAGE.parent))
        if lines > limit and key not in LONG_PENDING:
            long[key] = lines
    assert not long, f"modules over {LONGEST} lines ({LONGEST_PAPER} in paper/): {long}"
