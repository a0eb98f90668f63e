"""VO-MPC's solver backends: the :class:`PlanSolver` protocol the planner calls, and its
CasADi implementation (``sqpmethod`` or ``ipopt``, optional JIT compilation cached by hash).

A backend only solves: given the parameter vector and a warm start it returns the
decision vector, the multipliers and a status, or raises. Whether a plan is accepted (finite,
within :data:`~planners.vo_mpc.config.FEASIBILITY_TOL` of every constraint) is decided by
the planner, with the problem's own constraint function, whatever the backend.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, NamedTuple, Protocol, runtime_checkable

import casadi as ca
import numpy as np

from planners.vo_mpc.config import FEASIBILITY_TOL, VOMPCConfig
from planners.vo_mpc.numeric import NumericFunction, as_input
from planners.vo_mpc.problem import Problem

__all__ = [
    "CasadiSolver",
    "PlanSolver",
    "SolverError",
    "SolverResult",
    "casadi_solvers",
    "derivative_functions",
    "eliminated",
]

logger = logging.getLogger(__name__)

_NLPSOL_INPUTS: tuple[str, ...] = ("x0", "p", "lbx", "ubx", "lbg", "ubg", "lam_x0", "lam_g0")
"""An ``nlpsol``'s inputs, in order: what :meth:`CasadiSolver.solve` writes in place."""

_COMPILER_FLAGS: tuple[str, ...] = ("-O1", "-fPIC", "-shared")
"""gcc flags of the JIT build (-O1: most of -O3's speed at a fraction of its compile time)."""


class SolverResult(NamedTuple):
    """What one solve returned (before the planner's check).

    Attributes:
        x: the decision vector (:attr:`Problem.n_x`,) = (v_1x, v_1y, …, v_Nx, v_Ny) [m/s],
            then with soft constraints the K slot slacks [m].
        lam: the constraint multipliers (one per row of the problem's g), or None.
        status: the solver's return status, e.g. ``"Solve_Succeeded"``.
        success: whether the solver reports convergence (a feasible iterate at the
            iteration limit is accepted all the same).
    """

    x: np.ndarray
    lam: np.ndarray | None
    status: str
    success: bool


class SolverError(RuntimeError):
    """A solve that ended without an iterate; its message becomes the planner's status."""


@runtime_checkable
class PlanSolver(Protocol):
    """One solve of VO-MPC's NLP (:class:`~planners.vo_mpc.problem.Problem`).

    ``solve`` takes the parameter vector ``params`` (:meth:`Problem.pack`), the primal
    warm start ``x0`` (:attr:`Problem.n_x`,) and the multipliers' warm start ``lam0`` (or None), and
    returns a :class:`SolverResult`, or raises on failure (any exception; the planner
    catches it, counts no crash, and tries its next solver or falls back).
    """

    def solve(self, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None) -> SolverResult:
        """Solve from the warm start; raise if there is no iterate."""
        ...


class CasadiSolver:
    """A CasADi ``nlpsol`` over the problem, with the velocity boxes |v_x|, |v_y| <= v_max.

    A ``ca.Function`` is called through a :class:`~planners.vo_mpc.numeric.NumericFunction`
    (the same numbers as a keyword call with DMs, without the conversions); any other
    object is called as it is, by keyword, and read with its ``stats()``.

    Args:
        nlpsol: the CasADi solver (``ca.nlpsol``) of ``problem.nlp``.
        problem: the problem it solves (for the constraint bounds).
        max_speed: v_max [m/s], the bound of the boxes.
        hessian: the Hessian option it was built with (one of
            :data:`~planners.vo_mpc.config.HESSIANS`).
        library: the compiled shared library it loads, or None (not JIT-compiled).
    """

    def __init__(
        self,
        nlpsol: Any,
        problem: Problem,
        max_speed: float,
        hessian: str,
        library: Path | None = None,
    ) -> None:
        self.nlpsol = nlpsol
        self._call = NumericFunction(nlpsol) if isinstance(nlpsol, ca.Function) else nlpsol
        self.problem = problem
        self.max_speed = max_speed
        self.hessian = hessian
        self.library = library
        soft = problem.soft
        self._bounds: dict[str, Any] = {
            "lbx": problem.lbx if soft else -max_speed,
            "ubx": problem.ubx if soft else max_speed,
            "lbg": -np.inf,
            "ubg": problem.ubg,
        }
        names = getattr(self._call, "names_in", ())
        self._in_place = isinstance(self._call, NumericFunction) and names == _NLPSOL_INPUTS
        if self._in_place:  # x and lam_g, the outputs read
            self._outputs = tuple(self._call.names_out.index(k) for k in ("x", "lam_g"))

    def solve(self, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None) -> SolverResult:
        """One nlpsol call; raises what casadi raises, or :class:`SolverError` if it aborted."""
        # Box bounds |v_x|, |v_y| <= v_max are implied by the speed limit; they bound every
        # QP step, which keeps SQP from diverging where the linearised speed limit does not.
        # Slacks (soft constraints) are bounded below by 0.
        if self._in_place:
            x, lam = self._solve_in_place(params, x0, lam0)
        else:
            args: dict[str, Any] = {"x0": x0, "p": params, **self._bounds}
            if lam0 is not None:
                args["lam_g0"] = lam0
            if self.problem.soft:
                args["lam_x0"] = self._slack_bound_duals(lam0)
            sol = self._call(**args)
            x = np.asarray(sol["x"], dtype=np.float64).ravel()
            lam = np.asarray(sol["lam_g"], dtype=np.float64).ravel()
        try:
            stats = self._call.stats()
        except Exception as exc:
            # sqpmethod aborted inside an iteration (e.g. eigen-clip's eigensolver did not
            # converge): x is then just the warm start, feasible or not, and no plan.
            raise SolverError(f"aborted: {exc}") from exc
        return SolverResult(
            x, lam, str(stats.get("return_status", "")), bool(stats.get("success", False))
        )

    def _solve_in_place(
        self, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The keyword call's evaluation, written straight into the buffer's inputs (every
        input, as the call does; lam_g0 and lam_x0 default to 0): (x, lam_g), copies."""
        call = self._call
        x0_in, p_in, lbx_in, ubx_in, lbg_in, ubg_in, lam_x_in, lam_g_in = call.inputs
        bounds = self._bounds
        x0_in[...] = as_input(x0)
        p_in[...] = as_input(params)
        lbx_in[...] = bounds["lbx"]
        ubx_in[...] = bounds["ubx"]
        lbg_in[...] = bounds["lbg"]
        ubg_in[...] = bounds["ubg"]
        lam_g_in[...] = 0.0 if lam0 is None else as_input(lam0)
        if self.problem.soft:
            self._slack_bound_duals(lam0, out=lam_x_in)
        else:
            lam_x_in[...] = 0.0
        call.evaluate()
        x_out, lam_out = self._outputs
        return call.outputs[x_out].copy(), call.outputs[lam_out].copy()

    def _slack_bound_duals(
        self, lam0: np.ndarray | None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Warm start of the bound multipliers: 0 on the velocity boxes; on the scaled
        slack σ_j, min(Σ_k λ_jk / w − 1, 0) (casadi's sign: negative at an active lower
        bound; w the slack weight), which makes the Lagrangian stationary in σ_j for the
        VO multipliers λ_jk in ``lam0`` (and likewise for the walls' slack).

        Without it every SQP starts with a dual infeasibility of 1 at each slack resting
        on its bound, and the line search, which moves the duals by the primal step's
        length, takes several iterations to remove it.
        """
        problem = self.problem
        n, k = problem.n_steps, problem.n_slots
        lam_x = np.zeros(problem.n_x) if out is None else out
        slacks = lam_x[2 * n :]
        if lam0 is None:
            slacks[...] = 0.0
        else:
            lam0 = np.asarray(lam0)
            hard = problem.hard_steps * k  # the leading hard rows have no slack
            if problem.slack_per_step:  # one slack per VO row: its own multiplier
                slacks[: n * k] = lam0[: n * k]
                slacks[:hard] = 0.0
                slacks[n * k] = lam0[problem.n_vo_rows : problem.n_position_rows].sum()
            else:
                if k:  # (no obstacle slot: only the walls' slack)
                    slacks[:k] = lam0[hard : n * k].reshape(-1, k).sum(axis=0)
                slacks[k] = lam0[problem.n_vo_rows : problem.n_position_rows].sum()
        np.divide(slacks, problem.slack_weight, out=slacks)
        np.subtract(slacks, 1.0, out=slacks)
        np.minimum(slacks, 0.0, out=slacks)
        if out is not None:
            lam_x[: 2 * n] = 0.0
        return lam_x


def casadi_solvers(
    cfg: VOMPCConfig, problem: Problem, max_speed: float, *, eliminate: bool = True
) -> tuple[CasadiSolver, ...]:
    """The CasADi solvers of ``cfg``, in the order the planner tries them.

    First the configured Hessian's; with ``cfg.retry_exact`` (and a Hessian other than
    ``"exact"``) then the exact Hessian's, tried from the same warm start when the first
    returns no accepted plan. With ``cfg.jit`` each is compiled (or loaded from the cache).
    ``max_speed``: v_max [m/s]. ``eliminate``: give ``sqpmethod`` its Jacobian (both
    solvers share it) and the convex Hessian with common subexpressions eliminated
    (:func:`derivative_functions`); False: the functions as CasADi generates them.
    """
    derivatives = derivative_functions(problem) if eliminate and cfg.solver == "sqp" else {}
    solvers = [_make_solver(cfg, problem, max_speed, cfg.hessian, "vo_mpc", derivatives)]
    if cfg.retry_exact and cfg.hessian != "exact":
        exact = {"jac_fg": derivatives["jac_fg"]} if derivatives else {}
        solvers.append(_make_solver(cfg, problem, max_speed, "exact", "vo_mpc_exact", exact))
    return tuple(solvers)


def derivative_functions(problem: Problem) -> dict[str, ca.Function]:
    """``sqpmethod``'s derivative functions of ``problem`` with common subexpressions
    eliminated (``casadi.cse``), as its ``jac_fg`` and ``hess_lag`` options.

    ``jac_fg``: (x, p) -> (f, ∇f, g, ∂g/∂x), made by the factory call ``sqpmethod`` makes
    for its own ``nlp_jac_fg``; ``hess_lag``: :attr:`Problem.hess_lag` (the convex
    Hessian). Eliminating a subexpression only evaluates it once where the generated
    function evaluated it several times, on the same numbers: the outputs are bit for bit
    those of the plain functions (tested), and the SQP's iterates with them. The
    Jacobian's instructions drop by about 45% (22,164 to 12,498 at N = 10, K = 10) and the
    convex Hessian's by about 40%; the exact Hessian (the retry's) is left as CasADi
    builds it.
    """
    nlp = problem.nlp
    oracle = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])
    jac = oracle.factory("nlp_jac_fg", ["x", "p"], ["f", "grad:f:x", "g", "jac:g:x"])
    return {"jac_fg": eliminated(jac), "hess_lag": eliminated(problem.hess_lag)}


def eliminated(function: ca.Function) -> ca.Function:
    """The SX ``function`` with its common subexpressions eliminated (``casadi.cse``):
    the same name, inputs and outputs, each shared subexpression evaluated once."""
    inputs = function.sx_in()
    outputs = ca.cse(function.call(inputs))
    return ca.Function(function.name(), inputs, outputs, function.name_in(), function.name_out())


def _solver_options(cfg: VOMPCConfig, hessian: str) -> tuple[str, dict[str, Any]]:
    """The nlpsol plugin and its options for ``cfg`` with Hessian ``hessian``."""
    if cfg.solver == "ipopt":
        opts: dict[str, Any] = {
            "print_time": False,
            "error_on_fail": False,
            "show_eval_warnings": False,  # a NaN/Inf evaluation is a failed solve, counted
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": cfg.tol,
            "ipopt.acceptable_tol": 10.0 * cfg.tol,
            "ipopt.constr_viol_tol": 0.1 * FEASIBILITY_TOL,
            "ipopt.max_iter": cfg.max_iter,
            "ipopt.mu_strategy": "adaptive",
            "ipopt.warm_start_init_point": "yes",
            "ipopt.mu_init": 1e-3,
            "ipopt.warm_start_bound_push": 1e-6,
            "ipopt.warm_start_mult_bound_push": 1e-6,
        }
        if hessian == "limited-memory":
            opts["ipopt.hessian_approximation"] = "limited-memory"
        return "ipopt", opts
    qp_options: dict[str, Any] = {"error_on_fail": False}
    if cfg.qp_solver == "qpoases":
        qp_options.update({"printLevel": "none", "sparse": False})
    elif cfg.qp_solver == "osqp":
        qp_options.update(
            {
                "osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "polish": True},
                "warm_start_primal": True,
                "warm_start_dual": True,
            }
        )
    elif cfg.qp_solver == "qrqp":
        # qrqp's default of 1000 active-set iterations can take tens of seconds here; 100
        # were too few for some steps (the SQP then stalls: Search_Direction_Becomes_Too_Small)
        qp_options.update(
            {"print_iter": False, "print_header": False, "print_info": False, "max_iter": 200}
        )
    opts = {
        "print_time": False,
        "error_on_fail": False,
        "show_eval_warnings": False,  # a NaN/Inf evaluation is a failed solve, counted
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "qpsol": cfg.qp_solver,
        "qpsol_options": qp_options,
        "max_iter": cfg.max_iter,
        "max_iter_ls": 10,  # casadi's default of 3 backtracking steps makes SQP cycle here
        "tol_pr": 0.01 * FEASIBILITY_TOL,
        "tol_du": cfg.tol,
    }
    if hessian == "limited-memory":
        opts["hessian_approximation"] = "limited-memory"
    elif hessian == "exact":
        # Clip the Lagrangian Hessian's negative eigenvalues; casadi's default of 50
        # eigen-iterations often does not converge on these 2N x 2N matrices.
        opts.update({"convexify_strategy": "eigen-clip", "max_iter_eig": 500})
    return "sqpmethod", opts


def _compile(solver: Any, nlp: dict[str, Any], cache_dir: Path) -> Path:
    """C code for the NLP functions of ``solver``, compiled once and cached by source hash.

    The library holds ``nlp`` (x, p) -> (f, g) and every ``nlp_*`` derivative function the
    solver uses (its own Hessian included), so ``nlpsol(name, plugin, path)`` finds them.
    """
    gen = ca.CodeGenerator("vo_mpc_nlp.c")
    gen.add(ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"]))
    for name in solver.get_function():
        if name.startswith("nlp_"):
            gen.add(solver.get_function(name))
    code = gen.dump()
    key = hashlib.sha256(
        "\n".join([ca.__version__, " ".join(_COMPILER_FLAGS), code]).encode()
    ).hexdigest()[:20]
    library = cache_dir / f"vo_mpc_{key}.so"
    if library.exists():
        logger.debug("VO-MPC: using the cached compiled problem %s", library)
        return library
    cache_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache_dir) as tmp:
        source = Path(tmp) / f"vo_mpc_{key}.c"
        source.write_text(code)
        partial = Path(tmp) / library.name
        start = time.perf_counter()
        try:
            subprocess.run(
                ["gcc", *_COMPILER_FLAGS, str(source), "-o", str(partial), "-lm"],
                check=True,
                capture_output=True,
                text=True,
            )
        except (OSError, subprocess.CalledProcessError) as exc:
            detail = getattr(exc, "stderr", "") or str(exc)
            raise RuntimeError(f"VO-MPC: compiling the problem with gcc failed: {detail}") from exc
        os.replace(partial, library)  # atomic: parallel workers never see a partial file
    logger.info(
        "VO-MPC: compiled the problem in %.1f s to %s", time.perf_counter() - start, library
    )
    return library


def _cache_dir(cfg: VOMPCConfig) -> Path:
    """``cfg.cache_dir``, else ``$XDG_CACHE_HOME/vo-gym/casadi`` (default ``~/.cache/...``)
    if it can be written, else ``vo-gym-casadi`` in the temp dir."""
    if cfg.cache_dir is not None:
        return Path(cfg.cache_dir)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    path = Path(base) / "vo-gym" / "casadi"
    with contextlib.suppress(OSError):
        path.mkdir(parents=True, exist_ok=True)
    return path if os.access(path, os.W_OK) else Path(tempfile.gettempdir()) / "vo-gym-casadi"


def _make_solver(
    cfg: VOMPCConfig,
    problem: Problem,
    max_speed: float,
    hessian: str,
    name: str,
    derivatives: dict[str, ca.Function],
) -> CasadiSolver:
    """One nlpsol for the problem with ``hessian``; with ``cfg.jit`` compiled (or cached).
    ``derivatives``: derivative functions to give it (:func:`derivative_functions`)."""
    nlp = problem.nlp
    plugin, opts = _solver_options(cfg, hessian)
    symbolic_opts = dict(opts, expand=True)
    if hessian == "convex":
        symbolic_opts["hess_lag"] = problem.hess_lag
    symbolic_opts.update(derivatives)
    solver = ca.nlpsol(name, plugin, nlp, symbolic_opts)
    if not cfg.jit:
        return CasadiSolver(solver, problem, max_speed, hessian)
    library = _compile(solver, nlp, _cache_dir(cfg))
    compiled = ca.nlpsol(name, plugin, str(library), opts)
    return CasadiSolver(compiled, problem, max_speed, hessian, library)
