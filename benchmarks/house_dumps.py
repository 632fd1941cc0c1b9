"""Moves that change no number: run the same fixed scenarios on two revisions and compare.

    python3 benchmarks/house_dumps.py BASE [OTHER] [--route compiled|pinocchio] [--only NAME ...]

BASE and OTHER are git revisions of this repository; OTHER defaults to the work tree (the
current checkout, uncommitted changes included). Each revision is checked out into a temporary
git worktree (the work tree side runs in place) and run in a subprocess of its own with
``PYTHONPATH`` set to that tree (the child checks that ``pinhop`` is imported from there), the
same environment on both sides: ``PYTHONHASHSEED=0``, one BLAS thread, matplotlib's Agg backend,
a fresh temporary ``XDG_CACHE_HOME`` (no user plan cache) and ``PINHOP_KERNEL_DIR``, and the
kernel route fixed: ``--route compiled`` (default) sets ``CC`` to the system's C compiler and the
child fails unless the compiled step kernel loads; ``--route pinocchio`` sets ``CC`` to a
compiler that does not exist, so every compiled route falls back to Pinocchio's.

The scenarios, each from the revision's own committed plan file
(``pinhop/plan/seeds/step1.0_speed0.3_mu1.json`` read with ``GaitPlan.load``: never the user
cache, never a fresh solve of the nominal cycle):

- ``gait``: the nominal 3-cycle ``run_gait`` on ``World(mu=1)``;
- ``model``, ``push``, ``terrain``: one campaign trial each (``pinhop.campaign.replay``, fixed
  seeds, 2 cycles);
- ``liftoff``, ``flight``, ``touchdown``, ``hop``: the paper's examples, their ``main`` at fixed
  settings with ``--out`` a temporary folder, every trajectory their module-level
  ``simulate`` returns recorded, with their returned summary and the JSON files they write.

For each scenario the child dumps the raw float64 arrays (t, q, v, tau, lambda, event times) and
texts (event kinds, the mode log, the misses, the identified robot, the summary); the parent
compares sha256 digests side by side, prints a table, and on a difference the largest |delta|
per array. Exit status 1 on any difference (2 if a side failed to run).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

PLAN_FILE = "pinhop/plan/seeds/step1.0_speed0.3_mu1.json"
TRIALS = {"model": 3, "push": 7, "terrain": 3}  # category: seed (each runs both cycles)
TRIAL_CYCLES = 2
EXAMPLES = {
    "liftoff": ["--step", "0.05"],
    "flight": [],
    "touchdown": ["--duration", "3.0"],
    "hop": [],
}
SCENARIOS = ["gait", *TRIALS, *EXAMPLES]
WORK_TREE = "WORKTREE"
ADDED = {"jobs"}
"""Texts a later revision adds (the controller's job records, issue 26): compared where both
sides have them, listed as new where only one does."""


# ---------------------------------------------------------------- the child: one side's run


def _first(*names: str) -> Any:
    """The first attribute ``module.name`` that imports, of ``"module:name"`` candidates (the
    public names keep re-exports, but a revision may predate one)."""
    errors = []
    for spec in names:
        module, name = spec.split(":")
        try:
            return getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as error:
            errors.append(f"{spec}: {error}")
    raise ImportError("; ".join(errors))


def _json_text(value: Any) -> str:
    def default(x: Any) -> Any:
        if isinstance(x, np.ndarray):
            return x.tolist()
        if isinstance(x, (np.floating, np.integer, np.bool_)):
            return x.item()
        if hasattr(x, "__dataclass_fields__"):
            from dataclasses import asdict

            return asdict(x)
        return repr(x)

    return json.dumps(value, sort_keys=True, default=default)


def _trajectory_dump(prefix: str, traj: Any, arrays: dict, texts: dict) -> None:
    arrays[f"{prefix}t"] = traj.t
    arrays[f"{prefix}q"] = traj.q
    arrays[f"{prefix}v"] = traj.v
    arrays[f"{prefix}tau"] = traj.tau
    arrays[f"{prefix}lam"] = traj.lam
    arrays[f"{prefix}event_t"] = np.array([e.t for e in traj.events], dtype=float)
    texts[f"{prefix}events"] = _json_text([e.kind for e in traj.events])
    texts[f"{prefix}phase"] = _json_text(list(map(str, traj.phase)))


def _gait_dump(result: Any, arrays: dict, texts: dict) -> None:
    from dataclasses import asdict

    _trajectory_dump("", result.trajectory, arrays, texts)
    texts["modes"] = _json_text(result.modes)
    texts["misses"] = _json_text([c.misses for c in result.cycles])
    texts["identified"] = _json_text(
        None if result.identified is None else asdict(result.identified)
    )
    texts["ended"] = result.ended
    summary = result.summary()
    # the jobs' records (issue 26) carry measured wall times; their kinds, starts, deliveries
    # and outcomes are dumped apart
    jobs = summary.pop("jobs", [])
    texts["summary"] = _json_text(summary)
    if jobs:
        texts["jobs"] = _json_text([{k: v for k, v in j.items() if k != "wall"} for j in jobs])


def _example(tree: Path, name: str, args: list[str], arrays: dict, texts: dict) -> None:
    spec = importlib.util.spec_from_file_location(
        f"_house_example_{name}", tree / "examples" / f"{name}.py"
    )
    assert spec is not None and spec.loader is not None
    module: Any = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    recorded: list[Any] = []
    original = module.simulate

    def recording(*a: Any, **k: Any) -> Any:
        traj = original(*a, **k)
        recorded.append(traj)
        return traj

    module.simulate = recording
    with tempfile.TemporaryDirectory() as out:
        summary = module.main(["--out", out, *args])
        for path in sorted(Path(out).rglob("*.json")):
            texts[f"file:{path.relative_to(out)}"] = path.read_text().replace(out, "<OUT>")
        texts["summary"] = _json_text(summary).replace(out, "<OUT>")
    texts["trajectories"] = str(len(recorded))
    for k, traj in enumerate(recorded):
        _trajectory_dump(f"{k}.", traj, arrays, texts)


def child(tree: Path, out: Path, only: list[str]) -> None:
    import contextlib
    import io

    import pinhop

    where = Path(pinhop.__file__).resolve()
    if not where.is_relative_to(tree.resolve()):
        raise SystemExit(f"pinhop imported from {where}, not from {tree}")
    load_acrobot = _first("pinhop:load_acrobot")
    World = _first("pinhop:World")
    GaitPlan = _first("pinhop.plan:GaitPlan")
    run_gait = _first("pinhop.gait:run_gait")
    replay = _first("pinhop.campaign:replay")
    load_kernel = _first("pinhop.compiled:load_kernel", "pinhop.kernel:load_kernel")
    robot = load_acrobot()
    kernel = load_kernel(robot)
    route = os.environ["HOUSE_ROUTE"]
    if (kernel is not None) != (route == "compiled"):
        raise SystemExit(f"route {route!r} asked, but the compiled kernel is {kernel}")
    meta: dict[str, Any] = {"pinhop": str(where), "route": route, "wall": {}}
    for name in only:
        arrays: dict[str, np.ndarray] = {}
        texts: dict[str, str] = {}
        start = time.perf_counter()
        robot, plan = load_acrobot(), GaitPlan.load(tree / PLAN_FILE)  # fresh for each
        with contextlib.redirect_stdout(io.StringIO()):
            if name == "gait":
                _gait_dump(run_gait(robot, plan, 3, world=World(mu=1.0)), arrays, texts)
            elif name in TRIALS:
                spec, result = replay(name, TRIALS[name], TRIAL_CYCLES, plan=plan)
                texts["spec"] = _json_text(spec.to_json())
                _gait_dump(result, arrays, texts)
            else:
                _example(tree, name, EXAMPLES[name], arrays, texts)
        meta["wall"][name] = time.perf_counter() - start
        floats: dict[str, Any] = {k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()}
        np.savez(out / f"{name}.npz", **floats)
        (out / f"{name}.json").write_text(json.dumps(texts, sort_keys=True))
        print(f"  {name}: {meta['wall'][name]:.1f} s", file=sys.stderr, flush=True)
    (out / "meta.json").write_text(json.dumps(meta))


# ---------------------------------------------------------------- the parent: two sides


def _git(root: Path, *args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(root), *args], check=True, capture_output=True, text=True
    ).stdout.strip()


def _environment(tree: Path, route: str, scratch: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        PYTHONPATH=str(tree),
        PYTHONHASHSEED="0",
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        MPLBACKEND="Agg",
        XDG_CACHE_HOME=str(scratch / "cache"),
        PINHOP_KERNEL_DIR=str(scratch / "kernels"),
        HOUSE_ROUTE=route,
    )
    if route == "compiled":
        compiler = shutil.which("cc") or shutil.which("gcc")
        if compiler is None:
            raise SystemExit("--route compiled but no C compiler on the PATH")
        env["CC"] = compiler
    else:
        env["CC"] = str(scratch / "no-such-compiler")
    return env


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()[:12]


def _text_digest(s: str) -> str:
    return hashlib.sha256(s.encode()).hexdigest()[:12]


def _row(
    name: str, key: str, shape: str, left: str, right: str, note: str = "", mark: str = ""
) -> str:
    mark = mark or ("==" if left == right else "DIFF")
    return f"  {name:<10s} {key:<26s} {shape:>10s} {left:>14s} {right:>14s} {mark} {note}".rstrip()


def _compare(name: str, left: Path, right: Path) -> tuple[list[str], bool]:
    rows, same = [], True
    with np.load(left / f"{name}.npz") as fa, np.load(right / f"{name}.npz") as fb:
        a = {k: fa[k] for k in fa.files}
        b = {k: fb[k] for k in fb.files}
    ta = json.loads((left / f"{name}.json").read_text())
    tb = json.loads((right / f"{name}.json").read_text())
    for key in sorted(set(a) | set(b)):
        da = _digest(a[key]) if key in a else "-"
        db = _digest(b[key]) if key in b else "-"
        note = ""
        if da != db:
            same = False
            if key in a and key in b and a[key].shape == b[key].shape:
                delta = np.abs(a[key] - b[key])
                note = f"max|d| = {np.nanmax(delta) if delta.size else 0.0:.3e}"
                if np.isnan(a[key]).sum() != np.isnan(b[key]).sum():
                    note += " (nan pattern differs)"
            elif key in a and key in b:
                note = f"shape {a[key].shape} vs {b[key].shape}"
        shape = "x".join(map(str, (a[key] if key in a else b[key]).shape))
        rows.append(_row(name, key, shape, da, db, note))
    for key in sorted(set(ta) | set(tb)):
        da = _text_digest(ta[key]) if key in ta else "-"
        db = _text_digest(tb[key]) if key in tb else "-"
        note = ""
        if key in ADDED and (key in ta) != (key in tb):
            rows.append(_row(name, key, "text", da, db, "(a record the older side lacks)", "new"))
            continue
        if da != db:
            same = False
            va, vb = ta.get(key, ""), tb.get(key, "")
            pairs = enumerate(zip(va, vb, strict=False))
            at = next((i for i, (x, y) in pairs if x != y), min(len(va), len(vb)))
            lo, hi = max(0, at - 40), at + 60
            note = f"first differs at char {at}: {va[lo:hi]!r} vs {vb[lo:hi]!r}"
        rows.append(_row(name, key, "text", da, db, note))
    return rows, same


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", nargs="?", help="the base revision")
    parser.add_argument(
        "other",
        nargs="?",
        default=WORK_TREE,
        help=f"the other revision (default {WORK_TREE}: the current checkout)",
    )
    parser.add_argument("--route", choices=("compiled", "pinocchio"), default="compiled")
    parser.add_argument("--only", nargs="+", choices=SCENARIOS, default=SCENARIOS)
    parser.add_argument("--serial", action="store_true", help="run the sides one after the other")
    parser.add_argument("--child", nargs=2, metavar=("TREE", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        child(Path(args.child[0]), Path(args.child[1]), args.only)
        return 0
    if args.base is None:
        parser.error("give the base revision")
    root = Path(_git(Path(__file__).resolve().parent, "rev-parse", "--show-toplevel"))
    with tempfile.TemporaryDirectory(prefix="house-dumps-") as scratch_name:
        scratch = Path(scratch_name)
        sides = []
        for k, revision in enumerate((args.base, args.other)):
            if revision == WORK_TREE:
                tree, label = root, f"work tree ({_git(root, 'rev-parse', '--short', 'HEAD')}+)"
            else:
                commit = _git(root, "rev-parse", "--verify", f"{revision}^{{commit}}")
                tree = scratch / f"tree{k}"
                _git(root, "worktree", "add", "--detach", str(tree), commit)
                label = f"{revision} ({commit[:9]})"
            out = scratch / f"out{k}"
            out.mkdir()
            sides.append((revision, tree, out, label))
        try:
            command = [sys.executable, str(Path(__file__).resolve()), "--only", *args.only]
            processes = []
            for _, tree, out, label in sides:
                print(f"running {label} from {tree}", flush=True)
                env = _environment(tree, args.route, scratch)
                p = subprocess.Popen(
                    [*command, "--child", str(tree), str(out)], env=env, cwd=str(tree)
                )
                if args.serial:
                    p.wait()
                processes.append(p)
            codes = [p.wait() for p in processes]
            if any(codes):
                print(f"a side failed: exit codes {codes}")
                return 2
            left, right = sides[0][2], sides[1][2]
            print(f"\nroute {args.route}; left = {sides[0][3]}, right = {sides[1][3]}")
            walls = [json.loads((s[2] / "meta.json").read_text())["wall"] for s in sides]
            print(_row("scenario", "dump", "shape", "left sha256", "right sha256", mark=" "))
            all_same = True
            for name in args.only:
                rows, same = _compare(name, left, right)
                all_same = all_same and same
                print("\n".join(rows))
                verdict = "=> equal" if same else "=> DIFFERENT"
                print(f"  {name:<10s} {verdict} ({walls[0][name]:.0f} s, {walls[1][name]:.0f} s)")
            print("\nALL EQUAL" if all_same else "\nDIFFERENCES FOUND")
            return 0 if all_same else 1
        finally:
            for revision, tree, _, _ in sides:
                if revision != WORK_TREE:
                    subprocess.run(
                        ["git", "-C", str(root), "worktree", "remove", "--force", str(tree)],
                        check=False,
                    )


if __name__ == "__main__":
    sys.exit(main())
