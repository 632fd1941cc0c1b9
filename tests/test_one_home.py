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


TESTS = Path(__file__).resolve().parent
NAME_FUNCTIONS = {"getattr", "setattr", "hasattr", "delattr"}
PATCH_METHODS = {"setattr", "delattr"}  # monkeypatch's


def _private(name: str) -> bool:
    """An underscore-prefixed name that is not a dunder (``__file__``, ``__name__``, ...)."""
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _private_path(dotted: str) -> bool:
    return any(_private(part) for part in dotted.split("."))


def _root(node: ast.expr) -> ast.expr:
    while isinstance(node, ast.Attribute | ast.Subscript | ast.Call):
        node = node.func if isinstance(node, ast.Call) else node.value
    return node


def _private_uses(tree: ast.Module) -> list[tuple[int, str]]:
    """Where a test module reaches a private name of pinhop: imports one (``from pinhop.x
    import _y``, a private module), reads or sets an underscore-prefixed attribute (``obj._y``;
    on ``self``/``cls`` of the test's own classes and on what it imports from other libraries
    excepted), names one to getattr/setattr/hasattr/delattr or monkeypatch, or names a
    ``"pinhop.x._y"`` path. The test's own private helpers (``_run(...)``) are its business."""
    foreign = {"self", "cls"}  # names bound to other libraries' objects
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            ours = node.module.split(".")[0] == "pinhop"
            for alias in node.names:
                if ours and (_private(alias.name) or _private_path(node.module)):
                    found.append((node.lineno, f"from {node.module} import {alias.name}"))
                elif not ours:
                    foreign.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "pinhop":
                    if _private_path(alias.name):
                        found.append((node.lineno, f"import {alias.name}"))
                else:
                    foreign.add((alias.asname or alias.name).split(".")[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            root = _root(node)
            if not (isinstance(root, ast.Name) and root.id in foreign):
                found.append((node.lineno, ast.unparse(node)))
        elif isinstance(node, ast.Call) and len(node.args) >= 2:
            function = node.func
            named = isinstance(function, ast.Name) and function.id in NAME_FUNCTIONS
            patched = isinstance(function, ast.Attribute) and function.attr in PATCH_METHODS
            name = node.args[1]
            if (
                (named or patched)
                and isinstance(name, ast.Constant)
                and isinstance(name.value, str)
                and _private(name.value)
            ):
                found.append((node.lineno, ast.unparse(node)))
        elif (
            isinstance(node, ast.Constant)
            and isinstance(node.value, str)
            and node.value.startswith("pinhop.")
            and " " not in node.value
            and _private_path(node.value)
        ):
            found.append((node.lineno, repr(node.value)))
    return found


def test_tests_use_public_names_only():
    """The tests reach pinhop through its public names only (issue 21, deliverable 5): what a
    test needs is public API, documented, or the test goes through what is."""
    found = [
        f"{path.relative_to(TESTS)}:{line}: {use}"
        for path in sorted(TESTS.rglob("*.py"))
        for line, use in _private_uses(ast.parse(path.read_text()))
    ]
    assert found == []


def test_the_private_name_check_sees_each_way_in():
    """The check above on a module that reaches pinhop's privates in each way it looks for, and
    on one that only uses its own helpers, dunders and other libraries' privates."""
    reaching = ast.parse(
        "from pinhop.gait.tuning import _REST_MIN\n"
        "import pinhop._hidden\n"
        "from pinhop import load_acrobot\n"
        "qp._hessian\n"
        "load_acrobot()._model\n"
        "monkeypatch.setattr(check, '_KERNELS', {})\n"
        "getattr(qp, '_c')\n"
        "monkeypatch.setattr('pinhop.sim.sampled._kinds', None)\n"
    )
    assert [line for line, _ in _private_uses(reaching)] == [1, 2, 4, 5, 6, 7, 8]
    clean = ast.parse(
        "import numpy as np\n"
        "from proxsuite import proxqp\n"
        "import pinhop\n"
        "def _helper(x):\n"
        "    return x\n"
        "class _Fake:\n"
        "    def torque(self):\n"
        "        return self._tau\n"
        "_helper(pinhop.__file__)\n"
        "np._NoValue\n"
        "proxqp.dense._x\n"
        "getattr(nominal, 'm1')\n"
    )
    assert _private_uses(clean) == []
