"""One home per name (issue 21, deliverable 4, as far as it has landed): every public exception
of pinhop is defined in ``pinhop/errors.py``, nothing raises a bare built-in error, and the
plan's URDF hash and least normal force have one definition each. Read with ``ast``."""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "pinhop"
BUILTIN_ERRORS = {"ValueError", "RuntimeError", "TypeError", "KeyError", "Exception"}


@cache
def _trees() -> dict[Path, ast.Module]:
    return {path: ast.parse(path.read_text()) for path in sorted(PACKAGE.rglob("*.py"))}


def _is_exception(node: ast.ClassDef, known: set[str]) -> bool:
    names = {b.id if isinstance(b, ast.Name) else getattr(b, "attr", "") for b in node.bases}
    return bool(names & (known | BUILTIN_ERRORS))


def test_every_public_exception_is_defined_in_errors():
    trees = _trees()
    errors = trees[PACKAGE / "errors.py"]
    known = {n.name for n in errors.body if isinstance(n, ast.ClassDef)}
    elsewhere = [
        f"{path.relative_to(PACKAGE)}: {node.name}"
        for path, tree in trees.items()
        if path.name != "errors.py"
        for node in ast.walk(tree)
        if isinstance(node, ast.ClassDef)
        and not node.name.startswith("_")
        and _is_exception(node, known)
    ]
    assert elsewhere == []


def test_nothing_raises_a_bare_builtin_error():
    bare = [
        f"{path.relative_to(PACKAGE)}:{node.lineno}"
        for path, tree in _trees().items()
        for node in ast.walk(tree)
        if isinstance(node, ast.Raise)
        and isinstance(node.exc, ast.Call)
        and isinstance(node.exc.func, ast.Name)
        and node.exc.func.id in BUILTIN_ERRORS
    ]
    assert bare == []


def _definitions(name: str) -> list[str]:
    return [
        f"{path.relative_to(PACKAGE)}:{node.lineno}"
        for path, tree in _trees().items()
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef | ast.Assign)
        and (
            getattr(node, "name", None) == name
            or any(isinstance(t, ast.Name) and t.id == name for t in getattr(node, "targets", []))
        )
    ]


def test_one_urdf_hash_and_one_least_normal_force():
    urdf_sha = _definitions("urdf_sha")
    assert len(urdf_sha) == 1 and urdf_sha[0].startswith("robot/model.py"), urdf_sha
    assert len(_definitions("least_normal_force")) == 1
    assert len(_definitions("LAMBDA_MIN_FRACTION")) == 1


def _horner_loops() -> list[str]:
    """Places that run Horner's rule by hand: a loop whose body is ``v = v * x + c``."""
    found = []
    for path, tree in _trees().items():
        for loop in ast.walk(tree):
            if not isinstance(loop, ast.For):
                continue
            for node in loop.body:
                if (
                    isinstance(node, ast.Assign)
                    and isinstance(node.value, ast.BinOp)
                    and isinstance(node.value.op, ast.Add)
                    and isinstance(node.value.left, ast.BinOp)
                    and isinstance(node.value.left.op, ast.Mult)
                    and isinstance(node.value.left.left, ast.Name)
                    and [ast.unparse(t) for t in node.targets] == [node.value.left.left.id]
                ):
                    found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    return found


def test_one_horner():
    """One Horner convention (lowest degree first, numpy.polynomial's): one function."""
    named = [
        f"{path.relative_to(PACKAGE)}:{node.name}"
        for path, tree in _trees().items()
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef) and "horner" in node.name.lower()
    ]
    assert named == ["paper/polynomial.py:horner"]
    assert [place.split(":")[0] for place in _horner_loops()] == ["paper/polynomial.py"]


def test_horner_reads_lowest_degree_first():
    from pinhop.paper.polynomial import horner

    assert horner((1.0, 2.0, 3.0), 2.0) == 1.0 + 2.0 * 2.0 + 3.0 * 4.0
    assert horner((), 5.0) == 0.0


def _leaf(node: ast.expr) -> str | None:
    """``m1`` of ``m1``, ``p.m1`` or ``self.params.m1``; None for anything else."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    return None


# the products of parameters that make the first moment e2 = m2 c2 (and the CoM coefficient
# e2 / m) and the reduced mass m1 m2 / m of K1/K2; e1 = m1 c1 + m2 l1 is found as that sum
PLANAR_PRODUCTS = ({"m2", "c2"}, {"m1", "m2"})
FIRST_MOMENT_1 = [{"m1", "c1"}, {"m2", "l1"}]


def _product(node: ast.expr) -> set[str | None] | None:
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult):
        return {_leaf(node.left), _leaf(node.right)}
    return None


def test_one_com_coefficient_formula():
    """The first moments, the CoM coefficients and K1/K2's reduced mass are written once, in
    robot/planar.py; every other module takes them from there."""
    found = [
        f"{path.relative_to(PACKAGE)}:{node.lineno}"
        for path, tree in _trees().items()
        if path != PACKAGE / "robot" / "planar.py"
        for node in ast.walk(tree)
        if isinstance(node, ast.BinOp)
        and (
            _product(node) in PLANAR_PRODUCTS
            or (
                isinstance(node.op, ast.Add)
                and [_product(node.left), _product(node.right)] == FIRST_MOMENT_1
            )
        )
    ]
    assert found == []
    assert len(_definitions("com_coefficients")) == 1


def _module_names(tree: ast.Module) -> list[str]:
    """The public names a module defines at its top level (classes, functions, assignments;
    imports, i.e. re-exports, are not definitions)."""
    names = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.append(node.name)
        elif isinstance(node, ast.Assign):
            names += [t.id for t in node.targets if isinstance(t, ast.Name)]
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.append(node.target.id)
    return [name for name in names if not name.startswith("_")]


def test_no_public_name_is_defined_twice():
    """A public name means one thing in pinhop: no two modules define it (e.g. contact modes
    are CONTACT_MODES, the cycle's phases CYCLE_PHASES; the kernel log's LOG_COLUMNS, the
    campaign's CSV_COLUMNS; the gait's PlanSettings, the paper's LiftoffSettings)."""
    where: dict[str, list[str]] = {}
    for path, tree in _trees().items():
        for name in _module_names(tree):
            where.setdefault(name, []).append(str(path.relative_to(PACKAGE)))
    assert {name: paths for name, paths in where.items() if len(paths) > 1} == {}
