"""A measured study of faster phase A re-plans (issue 26: re-plans within 20 ms of wall time).

    PYTHONPATH=. python3 benchmarks/fast_replan.py [--reps R] [--dirs D] [--only NAMES]

The phase A NLP of the nominal gait (seeds/step1.0_speed0.3_mu1.json) is re-solved from the
nominal start plus an offset of 1, 3, 10 and 26 REPLAN_THRESHOLD units (each angle
0.1 deg, each rate 0.02 rad/s, times a random direction scaled to max |d_i| = 1) by:

    ipopt        today's solve (NLP.solve: IPOPT from the nominal knots, no duals)
    ipopt-ws     IPOPT from the nominal primal AND dual solution (warm_start_init_point,
                 mu_init 1e-6, warm-start pushes 1e-9)
    ipopt-ws-m   the same with mu_strategy monotone
    ipopt-ws4    the same warm start with mu_init 1e-4 and pushes 1e-6
    sqp-<qp>     CasADi sqpmethod, exact Hessian, 1, 2, 3 iterations from the nominal
                 primal-dual solution (a real-time iteration), QP by qrqp / osqp / proxqp
                 (qrqp did not return within 15 min on one step: --qps osqp proxqp)
    rti-<qp>     the same iteration written out with a proximal term rho*I on the Hessian
                 (--rho, default 1e-2), full steps; a chain stops once it has taken 2 s
    fatrop       fatrop with structure_detection auto (if it accepts the problem)
    ipopt-jit    today's solve with the NLP's functions compiled (jit, gcc -O1)

Only the solve is timed (no dense check, no refinement, no margins ladder). Each figure is
the median over --reps repetitions (the machine has 2 cores and may be loaded). The columns:
wall median [ms], iterations, max constraint violation (bounds on g and x, in each row's own
units), cost relative to the converged IPOPT solve of the same case ((f - f_ipopt)/|f_ipopt|).
Nothing under pinhop/ is changed; private attributes of the NLP are read.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import casadi as ca
import numpy as np

from pinhop.gait.tuning import REPLAN_THRESHOLD
from pinhop.plan import GaitPlan
from pinhop.plan.replan import PhaseAReplanner
from pinhop.plan.replan.problems import REPLAN_ITERATIONS, remaining
from pinhop.robot.model import load_acrobot

SEED = "pinhop/plan/seeds/step1.0_speed0.3_mu1.json"
OFFSETS = (1, 3, 10, 26)
ROWS: list[tuple] = []


class Case:
    """The phase A NLP of the nominal plan, its bounds, parameters and nominal solution."""

    def __init__(self) -> None:
        robot = load_acrobot()
        self.plan = GaitPlan.load(SEED, robot)
        replanner = PhaseAReplanner(robot, self.plan, self.plan.settings)
        self.nlp = nlp = replanner._nlp
        self.tol = self.plan.settings.tolerance
        self.start = self.plan.knots["A"][:, 0].copy()
        self.base = {**replanner._parameters, "latest_end": self.plan.durations["A"]}
        self.guess = remaining(robot, self.plan, "A", 0.0)
        t0 = time.perf_counter()
        nlp.solve(self.params(self.start), self.guess, self.tol, REPLAN_ITERATIONS)
        self.build_ipopt = time.perf_counter() - t0
        self.lbx, self.ubx = np.concatenate(nlp._lbx), np.concatenate(nlp._ubx)
        self.lbg, self.ubg = np.concatenate(nlp._lbg), np.concatenate(nlp._ubg)
        self.X = ca.vertcat(*[ca.vec(s) for _, s, _ in nlp._vars])
        self.P = ca.vertcat(*[ca.vec(s) for _, s, _ in nlp._params])
        self.G = ca.vertcat(*nlp._g)
        self.problem = {"x": self.X, "p": self.P, "f": nlp._cost, "g": self.G}
        self.fg = ca.Function("fg", [self.X, self.P], [nlp._cost, self.G])
        ig = nlp.initial_guess()
        for k, v in self.guess.items():
            if k in ig:
                ig[k] = np.broadcast_to(np.asarray(v, float), ig[k].shape)
        self.x0 = np.clip(
            np.concatenate([v.ravel(order="F") for v in ig.values()]), self.lbx, self.ubx
        )
        # the nominal primal-dual solution (converged, from the nominal start)
        res = self.raw(self.start, self.x0)
        self.xs, self.lx, self.lg = (np.array(res[k]).ravel() for k in ("x", "lam_x", "lam_g"))
        self.f_nom = float(res["f"])
        self.unit = np.array([*[REPLAN_THRESHOLD[0]] * 2, *[REPLAN_THRESHOLD[1]] * 2])
        eq = self.lbg == self.ubg
        act = (np.abs(self.lg) > 1e-7) & ~eq
        print(
            f"phase A NLP: {self.X.shape[0]} variables, {self.G.shape[0]} constraints "
            f"({eq.sum()} equalities), {self.P.shape[0]} parameters; active at the nominal "
            f"solution: {act.sum()} inequalities, {(np.abs(self.lx) > 1e-7).sum()} bounds; "
            f"first build + solve {self.build_ipopt:.1f} s"
        )

    def params(self, x_start: np.ndarray) -> dict:
        return {**self.base, "x_start": np.asarray(x_start).reshape(4, 1)}

    def pvec(self, x_start: np.ndarray) -> np.ndarray:
        pars = {**self.nlp._defaults, **self.params(x_start)}
        return np.concatenate(
            [
                np.broadcast_to(np.asarray(pars[n], dtype=float), sh).ravel(order="F")
                for n, _, sh in self.nlp._params
            ]
        )

    def raw(self, x_start: np.ndarray, x0: np.ndarray, **duals: np.ndarray) -> dict:
        self.nlp._cap.limit, self.nlp._cap.count = REPLAN_ITERATIONS, 0
        return self.nlp._solver(
            x0=x0,
            p=self.pvec(x_start),
            lbx=self.lbx,
            ubx=self.ubx,
            lbg=self.lbg,
            ubg=self.ubg,
            **duals,
        )

    def bounds(self, x_start: np.ndarray) -> dict:
        return dict(p=self.pvec(x_start), lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)

    def quality(self, x_start: np.ndarray, x: np.ndarray) -> tuple[float, float]:
        """(cost, max violation of the bounds on g and x) of x."""
        f, g = (np.array(v).ravel() for v in self.fg(x, self.pvec(x_start)))
        viol = max(
            np.max(np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0)),
            np.max(np.maximum(self.lbx - x, 0) + np.maximum(x - self.ubx, 0)),
        )
        return float(f[0]), float(viol)


def starts(case: Case, dirs: int) -> list[tuple[int, int, np.ndarray]]:
    rng = np.random.default_rng(0)
    out = []
    for j in range(dirs):
        d = rng.normal(size=4)
        d = d / np.abs(d).max()
        for k in OFFSETS:
            out.append((k, j, case.start + k * case.unit * d))
    return out


def record(method: str, k: int, walls: list[float], iters, viol, rel, note: str = "") -> None:
    ROWS.append((method, k, 1e3 * float(np.median(walls)), iters, viol, rel, note))
    print(
        f"  {method:<14} off {k:>2}: {1e3 * np.median(walls):8.1f} ms  it {iters!s:>4}  "
        f"viol {viol:8.1e}  rel {rel:+9.1e}  {note}",
        flush=True,
    )


def run_ipopt(case: Case, cases, reps: int, ref: dict) -> None:
    print("1. today's IPOPT solve (NLP.solve from the nominal knots)")
    for k, j, xst in cases:
        walls = []
        for _ in range(reps):
            t0 = time.perf_counter()
            sol = case.nlp.solve(case.params(xst), case.guess, case.tol, REPLAN_ITERATIONS)
            walls.append(time.perf_counter() - t0)
        st = case.nlp._solver.stats()
        f, viol = case.quality(xst, sol.x)
        ref[(k, j)] = (f, sol.x)
        t_hess = st.get("t_wall_nlp_hess_l", float("nan"))
        t_jac = st.get("t_wall_nlp_jac_g", float("nan"))
        record(
            "ipopt",
            k,
            walls,
            sol.iterations,
            viol,
            0.0,
            f"{sol.status[:14]} hess {1e3 * t_hess:.0f} ms jac {1e3 * t_jac:.0f} ms",
        )


IPOPT_WS = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_bound_frac": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_frac": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}


def ipopt_solver(case: Case, extra: dict, name: str = "s") -> tuple[ca.Function, float]:
    opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.sb": "yes",
        "ipopt.tol": case.tol,
        "ipopt.max_iter": REPLAN_ITERATIONS,
        **extra,
    }
    t0 = time.perf_counter()
    solver = ca.nlpsol(name, "ipopt", case.problem, opts)
    solver(x0=case.xs, **case.bounds(case.start))  # the first call finishes the build
    return solver, time.perf_counter() - t0


def run_solver(
    case: Case, cases, reps: int, ref: dict, method: str, solver: ca.Function, duals: bool
) -> None:
    for k, j, xst in cases:
        walls = []
        for _ in range(reps):
            args = dict(x0=case.xs, **case.bounds(xst))
            if duals:
                args.update(lam_x0=case.lx, lam_g0=case.lg)
            else:
                args["x0"] = case.x0
            t0 = time.perf_counter()
            res = solver(**args)
            walls.append(time.perf_counter() - t0)
        st = solver.stats()
        x = np.array(res["x"]).ravel()
        f, viol = case.quality(xst, x)
        fr = ref[(k, j)][0]
        n_it = st.get("iter_count", -1)
        t_f = sum(
            st.get(f"t_wall_{n}", 0.0)
            for n in ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")
        )
        record(
            method,
            k,
            walls,
            n_it,
            viol,
            (f - fr) / abs(fr),
            f"{str(st.get('return_status'))[:14]} fun evals {1e3 * t_f:.0f} ms",
        )


def run_ipopt_ws(case: Case, cases, reps: int, ref: dict) -> None:
    print("2. IPOPT warm-started with the nominal primal and dual solution")
    milder = {**{k: 1e-6 for k in IPOPT_WS if "push" in k or "frac" in k}, "ipopt.mu_init": 1e-4}
    for method, extra in (
        ("ipopt-ws", {}),
        ("ipopt-ws-m", {"ipopt.mu_strategy": "monotone"}),
        ("ipopt-ws4", milder),
    ):
        solver, build = ipopt_solver(case, {**IPOPT_WS, **extra}, method.replace("-", "_"))
        print(f"  ({method} built in {build:.1f} s)")
        run_solver(case, cases, reps, ref, method, solver, duals=True)


QP_OPTIONS = {
    "qrqp": {"print_iter": False, "print_header": False, "error_on_fail": False, "max_iter": 100},
    "osqp": {
        "error_on_fail": False,
        "warm_start_primal": True,
        "warm_start_dual": True,
        "osqp": {
            "verbose": False,
            "eps_abs": 1e-9,
            "eps_rel": 1e-9,
            "max_iter": 20000,
            "polish": True,
        },
    },
    "proxqp": {"error_on_fail": False, "proxqp": {"eps_abs": 1e-9, "max_iter": 1000}},
    "hpipm": {"error_on_fail": False},
}


def run_sqp(case: Case, cases, reps: int, ref: dict, qps: list[str]) -> None:
    print("3. sqpmethod, exact Hessian, 1-3 iterations from the nominal primal-dual solution")
    for qp in qps:
        if not ca.has_conic(qp):
            print(f"  {qp}: not in this casadi wheel")
            continue
        opts = {
            "qpsol": qp,
            "qpsol_options": QP_OPTIONS[qp],
            "hessian_approximation": "exact",
            "max_iter": 1,
            "print_header": False,
            "print_iteration": False,
            "print_time": False,
            "print_status": False,
            "error_on_fail": False,
            "convexify_strategy": "regularize",
            "max_iter_ls": 0,
        }
        t0 = time.perf_counter()
        try:
            solver = ca.nlpsol(f"sqp_{qp}", "sqpmethod", case.problem, opts)
            solver(x0=case.xs, lam_x0=case.lx, lam_g0=case.lg, **case.bounds(case.start))
        except RuntimeError as exc:
            print(f"  sqp-{qp}: failed to build/run: {str(exc).splitlines()[-1][:120]}")
            continue
        print(
            f"  (sqp-{qp} built in {time.perf_counter() - t0:.1f} s; one SQP step per call, "
            "chained: the k-th call starts at the (k-1)-th's primal-dual point)"
        )
        for k, j, xst in cases:
            per = {1: [], 2: [], 3: []}
            x1 = x2 = None
            for _ in range(reps):
                x, lx, lg, acc = case.xs, case.lx, case.lg, 0.0
                for it in (1, 2, 3):
                    args = dict(x0=x, lam_x0=lx, lam_g0=lg, **case.bounds(xst))
                    t0 = time.perf_counter()
                    try:
                        res = solver(**args)
                    except RuntimeError as exc:
                        print(
                            f"  sqp-{qp} off {k} step {it}: failed "
                            f"({' '.join(str(exc).split())[-60:]})"
                        )
                        break
                    acc += time.perf_counter() - t0
                    per[it].append(acc)
                    x, lx, lg = (np.array(res[n]).ravel() for n in ("x", "lam_x", "lam_g"))
                    if it == 1:
                        x1 = x
                    elif it == 2:
                        x2 = x
            fr = ref[(k, j)][0]
            st = solver.stats()
            done = {1: x1, 2: x2, 3: x}
            for it, xi in done.items():
                if not per[it] or xi is None:
                    continue
                f, viol = case.quality(xst, xi)
                record(
                    f"sqp-{qp}",
                    k,
                    per[it],
                    it,
                    viol,
                    (f - fr) / abs(fr),
                    str(st.get("return_status"))[:20] if it == 3 else "",
                )


def run_rti(case: Case, cases, reps: int, ref: dict, qps: list[str], rho: float) -> None:
    """The same real-time iteration, written out: the QP of the exact Lagrangian Hessian plus a
    proximal term rho*I (the reduced Hessian at the nominal solution is singular, see the
    sqpmethod rows), full steps, primal and dual taken from the QP."""
    print(f"3b. hand-written SQP (exact Hessian + {rho:g} I, full step), 1-3 iterations")
    lam = ca.SX.sym("lam", case.G.shape[0])
    lag = case.problem["f"] + ca.dot(lam, case.G)
    hess = ca.hessian(lag, case.X)[0]
    jac = ca.jacobian(case.G, case.X)
    grad = ca.gradient(case.problem["f"], case.X)
    t0 = time.perf_counter()
    funs = ca.Function("rti", [case.X, case.P, lam], [hess, grad, jac, case.G])
    h_sp, a_sp = hess.sparsity(), jac.sparsity()
    h_sp = h_sp + ca.Sparsity.diag(case.X.shape[0])
    build = time.perf_counter() - t0
    for qp in qps:
        if not ca.has_conic(qp):
            continue
        try:
            qsol = ca.conic(f"q_{qp}", qp, {"h": h_sp, "a": a_sp}, QP_OPTIONS[qp])
        except RuntimeError as exc:
            print(f"  rti-{qp}: {str(exc).splitlines()[-1][:120]}")
            continue
        print(f"  (rti-{qp}: functions built in {build:.1f} s)")
        eye = rho * ca.DM.eye(case.X.shape[0])
        for k, j, xst in cases:
            per = {1: [], 2: [], 3: []}
            xs_it = {}
            for _ in range(reps):
                x, lx, lg, acc = case.xs, case.lx, case.lg, 0.0
                p = case.pvec(xst)
                for it in (1, 2, 3):
                    t0 = time.perf_counter()
                    h, g, a, gv = funs(x, p, lg)
                    gv = np.array(gv).ravel()
                    try:
                        res = qsol(
                            h=h + eye,
                            g=g,
                            a=a,
                            lba=case.lbg - gv,
                            uba=case.ubg - gv,
                            lbx=case.lbx - x,
                            ubx=case.ubx - x,
                            x0=0,
                            lam_x0=lx,
                            lam_a0=lg,
                        )
                    except RuntimeError as exc:
                        print(f"  rti-{qp} off {k}: QP failed ({str(exc).split(':')[-1][:80]})")
                        break
                    x = x + np.array(res["x"]).ravel()
                    lx, lg = np.array(res["lam_x"]).ravel(), np.array(res["lam_a"]).ravel()
                    acc += time.perf_counter() - t0
                    per[it].append(acc)
                    xs_it[it] = x
                    if not np.isfinite(x).all():
                        break
                    if acc > 2.0:
                        break
            fr = ref[(k, j)][0]
            for it in sorted(xs_it):
                f, viol = case.quality(xst, xs_it[it])
                record(
                    f"rti-{qp}",
                    k,
                    per[it],
                    it,
                    viol,
                    (f - fr) / abs(fr),
                    f"|x-x_ipopt| {np.abs(xs_it[it] - ref[(k, j)][1]).max():.1e}",
                )


def run_fatrop(case: Case, cases, reps: int, ref: dict) -> None:
    print("4. fatrop, structure_detection auto")
    if not ca.has_nlpsol("fatrop"):
        print("  fatrop: not in this casadi wheel")
        return
    opts = {
        "structure_detection": "auto",
        "print_time": False,
        "error_on_fail": False,
        "equality": [bool(e) for e in case.lbg == case.ubg],
        "expand": True,
        "fatrop": {
            "print_level": 0,
            "tol": case.tol,
            "max_iter": 500,
            "mu_init": 1e-6,
            "warm_start_init_point": True,
        },
    }
    t0 = time.perf_counter()
    try:
        solver = ca.nlpsol("fatrop", "fatrop", case.problem, opts)
        solver(x0=case.xs, lam_x0=case.lx, lam_g0=case.lg, **case.bounds(case.start))
    except Exception as exc:
        msg = " ".join(str(exc).split())
        print(f"  fatrop: refused the problem: ...{msg[-300:]}")
        ROWS.append(
            ("fatrop", "-", float("nan"), "-", float("nan"), float("nan"), "refused: " + msg[-120:])
        )
        return
    print(f"  (fatrop built in {time.perf_counter() - t0:.1f} s)")
    run_solver(case, cases, reps, ref, "fatrop", solver, duals=True)


def run_jit(case: Case, cases, reps: int, ref: dict, flags: str) -> None:
    print(f"5. IPOPT with the NLP's functions compiled (jit, gcc {flags})")
    tmp = tempfile.mkdtemp(prefix="pinhop_jit_")
    cwd = os.getcwd()
    os.chdir(tmp)  # casadi writes the jit sources in the working directory
    try:
        extra = {
            "jit": True,
            "compiler": "shell",
            "jit_options": {"flags": [flags], "verbose": False, "compiler": "gcc"},
        }
        for method, more in (("ipopt-jit", {}), ("ipopt-ws-jit", IPOPT_WS)):
            solver, build = ipopt_solver(case, {**extra, **more}, method.replace("-", "_"))
            print(f"  ({method} built and compiled in {build:.1f} s)")
            os.chdir(cwd)
            run_solver(case, cases, reps, ref, method, solver, duals=method != "ipopt-jit")
            os.chdir(tmp)
    finally:
        os.chdir(cwd)


def table() -> None:
    print("\nmethod           offset  wall median [ms]  iterations  max violation  cost rel. IPOPT")
    groups: dict[tuple, list] = {}
    for m, k, w, it, v, r, _ in ROWS:
        groups.setdefault((m, k, it if m.startswith("sqp") else None), []).append((w, it, v, r))
    for (m, k, _key), vals in groups.items():
        w = np.median([v[0] for v in vals])
        its = [v[1] for v in vals]
        it_s = (
            f"{min(its)}-{max(its)}"
            if isinstance(its[0], int) and min(its) != max(its)
            else str(its[0])
        )
        v = max(v[2] for v in vals)
        r = max((v[3] for v in vals), key=abs)
        print(f"{m:<16} {k!s:>6}  {w:16.1f}  {it_s:>10}  {v:13.1e}  {r:+15.1e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--dirs", type=int, default=3)
    parser.add_argument("--only", nargs="*", default=["ipopt-ws", "sqp", "rti", "fatrop", "jit"])
    parser.add_argument("--qps", nargs="*", default=["osqp", "proxqp"])
    parser.add_argument("--jit-flags", default="-O1")
    parser.add_argument("--rho", type=float, default=1e-2)
    args = parser.parse_args()
    case = Case()
    cases = starts(case, args.dirs)
    ref: dict = {}
    run_ipopt(case, cases, args.reps, ref)
    if "ipopt-ws" in args.only:
        run_ipopt_ws(case, cases, args.reps, ref)
    if "sqp" in args.only:
        run_sqp(case, cases, args.reps, ref, args.qps)
    if "rti" in args.only:
        run_rti(case, cases, args.reps, ref, args.qps, args.rho)
    if "fatrop" in args.only:
        run_fatrop(case, cases, args.reps, ref)
    if "jit" in args.only:
        run_jit(case, cases, args.reps, ref, args.jit_flags)
    table()


if __name__ == "__main__":
    main()
