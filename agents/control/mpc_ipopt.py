"""Baseline for the benchmark: the navigation MPC's QP (Eq. 4.4, `agents.control.mpc`) solved
by IPOPT through CasADi instead of OSQP.

Same problem to the last row: `IpoptNavigationMpc` is a `NavigationMpc` whose backend hands
the very matrices ``P``, ``A`` and per-solve vectors ``q``, ``l``, ``u`` to a pre-built
``casadi.nlpsol`` (objective ``1/2 z' P z + q' z``, constraints ``l <= A z <= u``), warm
started from the shifted previous primal and multipliers, with IPOPT told that the
Hessian and Jacobians are constant. The funnel, the terminal set, the guard and the result
are shared, so closed-loop costs of the two can be compared directly.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

from agents.control.mpc import NavigationMpc, SolveStatus

__all__ = ["IpoptNavigationMpc"]


def _to_casadi(mat: sp.spmatrix) -> ca.DM:
    csc = sp.csc_matrix(mat)
    sparsity = ca.Sparsity(csc.shape[0], csc.shape[1], csc.indptr.tolist(), csc.indices.tolist())
    return ca.DM(sparsity, csc.data)


class IpoptNavigationMpc(NavigationMpc):
    """`NavigationMpc` with IPOPT (CasADi ``nlpsol``) as the QP backend; benchmark only."""

    def _setup_backend(self) -> None:
        z = ca.SX.sym("z", self._nz)
        q = ca.SX.sym("q", self._nz)
        p_mat = _to_casadi(self._P)
        a_mat = _to_casadi(self._A)
        objective = 0.5 * ca.dot(z, ca.mtimes(p_mat, z)) + ca.dot(q, z)
        nlp = {"x": z, "p": q, "f": objective, "g": ca.mtimes(a_mat, z)}
        opts = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-8,
            "ipopt.max_iter": 500,
            "ipopt.hessian_constant": "yes",
            "ipopt.jac_c_constant": "yes",
            "ipopt.jac_d_constant": "yes",
            "ipopt.warm_start_init_point": "yes",
            "ipopt.warm_start_bound_push": 1e-6,
            "ipopt.warm_start_mult_bound_push": 1e-6,
            "ipopt.mu_init": 1e-4,
        }
        self._nlp = ca.nlpsol("nav_mpc_ipopt", "ipopt", nlp, opts)
        self._lam: np.ndarray | None = None

    def _update_cost_vector(self) -> None:
        """``q`` is passed as a parameter on every call."""

    def reset(self) -> None:
        super().reset()
        self._lam = None

    def _solve_qp(self) -> tuple[np.ndarray, int, SolveStatus]:
        args: dict[str, object] = {"p": self._qvec, "lbg": self._l, "ubg": self._u}
        if self._z is not None and self._lam is not None:
            args["x0"] = self._shift_primal(self._z)
            args["lam_g0"] = self._shift_dual(self._lam)
        sol = self._nlp(**args)
        stats = self._nlp.stats()
        z = np.asarray(sol["x"]).ravel()
        iters = int(stats.get("iter_count", 0))
        if not np.all(np.isfinite(z)):
            return (np.zeros(self._nz), iters, SolveStatus.FALLBACK)
        self._z = z.copy()
        self._lam = np.asarray(sol["lam_g"]).ravel().copy()
        if stats.get("success", False):
            return (self._z, iters, SolveStatus.OPTIMAL)
        return (self._z, iters, SolveStatus.INACCURATE)
