"""Partially separable NLPs with exact derivatives assembled from one small point function.

A direct-collocation NLP is, apart from linear terms, a sum of copies of the same model
evaluated at every grid point:

    min_z   wᵀ vec(Y) + ½ zᵀ H z
    s.t.    lbg ≤ A z + B vec(Y) ≤ ubg,        Y[:, k] = φ(z[I[:, k]], p, q_k),   k = 0..M−1,

where φ (the point function) reads only its own slice of variables z[I[:, k]]. The optional
point data q_k = Q(z, p)[:, k] enter φ without being differentiated: they carry local Taylor
models of sub-functions whose value, slope and curvature at the current z are exact (the
rotor maps' splines: see model.symbolic.map_data_function, compiled with zero derivatives in
ocp/rotor_models.py), so φ's first and second derivatives stay exact while φ itself is a
polynomial in them, cheap to differentiate. Differentiating
the whole NLP graph at once (CasADi's default) costs colouring and AD over M copies of φ, which
for the BEM model was ~30 s of set-up. Here φ's Jacobian and the Hessian of μᵀφ are derived
once, on φ alone (SX), mapped over the grid, and scattered into the global sparse matrices:

    ∂g/∂z      = A + B · blockdiag(∂φ/∂w_k) · P_k
    ∇²_z L     = Σ_k P_kᵀ ∇²_w (μ_kᵀ φ)(w_k) P_k + σ H,     μ = reshape(Bᵀ λ_g + σ w)

Exact, and the set-up cost is that of one point, independent of the grid size.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..compiled import compiled


def _dm_sparse(matrix) -> ca.DM:
    """scipy.sparse → CasADi DM with the same sparsity."""
    csc = sp.csc_matrix(matrix)
    csc.sort_indices()
    pattern = ca.Sparsity(csc.shape[0], csc.shape[1], csc.indptr.tolist(), csc.indices.tolist())
    return ca.DM(pattern, csc.data.tolist())


def _scatter(rows, cols, shape):
    """Sparsity of the assembled matrix and the (nnz × len(rows)) 0/1 matrix that sums every
    contribution into its nonzero (duplicates add up)."""
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    # column-major keys: their sorted unique values are the nonzeros in CasADi's storage order
    keys, target = np.unique(cols * shape[0] + rows, return_inverse=True)
    labels = sp.csc_matrix((np.ones(len(keys)), (keys % shape[0], keys // shape[0])), shape=shape)
    labels.sort_indices()
    pattern = ca.Sparsity(shape[0], shape[1], labels.indptr.tolist(), labels.indices.tolist())
    summation = sp.csc_matrix((np.ones(len(rows)), (target.ravel(), np.arange(len(rows)))), shape=(len(keys), len(rows)))
    return pattern, _dm_sparse(summation)


class MemoizedNumeric(ca.Callback):
    """A function of the NLP variables evaluated numerically (``evaluate`` on numpy arrays)
    and memoized on its inputs: IPOPT asks for f, g, ∇f, ∂g/∂z and ∇²L at the same iterate.
    Derivatives, which CasADi only needs to exist here (the solver uses the assembled ones),
    come from the symbolic form ``exact`` (same inputs and outputs; a constant ``exact``
    makes data that are held fixed when differentiating)."""

    def __init__(self, name: str, evaluate, exact: ca.Function):
        ca.Callback.__init__(self)
        self.evaluate, self.exact = evaluate, exact
        self._key, self._value = None, None
        self.construct(name, {"enable_fd": False})

    def get_n_in(self):
        return self.exact.n_in()

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return self.exact.sparsity_in(i)

    def get_sparsity_out(self, i):
        return self.exact.sparsity_out(i)

    def eval(self, arg):
        values = [np.asarray(a.nonzeros()) for a in arg]
        key = b"".join(v.tobytes() for v in values)
        if key != self._key:
            self._key, self._value = key, self.evaluate(*values)
        return [self._value]

    @staticmethod
    def _derivative(fn, name, inames, onames, opts):
        args = [ca.MX.sym(f"a{i}", fn.sparsity_in(i)) for i in range(fn.n_in())]
        return ca.Function(name, args, list(fn.call(args)), inames, onames, opts)

    def has_forward(self, nfwd):
        return True

    def get_forward(self, nfwd, name, inames, onames, opts):
        return self._derivative(self.exact.forward(nfwd), name, inames, onames, opts)

    def has_reverse(self, nadj):
        return True

    def get_reverse(self, nadj, name, inames, onames, opts):
        return self._derivative(self.exact.reverse(nadj), name, inames, onames, opts)


class SeparableNLP:
    """Builds the nlpsol problem dictionary and the exact jac_g / hess_lag functions."""

    def __init__(self, point: ca.Function, index: np.ndarray, nz: int, n_p: int,
                 linear_a, linear_b, objective_weights: np.ndarray, point_parameters, point_data=None,
                 numeric_point_parameters=None, numeric_point_data=None, objective_hessian=None):
        """``point``: SX function (w, p_point, q) → y; ``index``: (nw × M) integer positions of
        each point's w in z; ``linear_a`` (ng × nz) and ``linear_b`` (ng × ny·M): scipy.sparse;
        ``objective_weights``: (ny·M,); ``point_parameters``: MX p (n_p) → p_point;
        ``point_data``: (MX z, MX p) → Q (nq × M), or None when φ takes no data (nq = 0);
        ``numeric_point_parameters`` / ``numeric_point_data``: the same on numpy arrays (then
        f and g evaluate the compiled φ directly, not through CasADi's graph);
        ``objective_hessian``: H (nz × nz, symmetric scipy.sparse) of a quadratic term, or None."""
        self.point = point
        nw, M = index.shape
        ny = point.size1_out(0)
        assert point.size1_in(0) == nw
        self.nz, self.M, self.ny = nz, M, ny
        w_sym = ca.SX.sym("w", nw)
        pp_sym = ca.SX.sym("p", point.size1_in(1))
        mu_sym = ca.SX.sym("mu", ny)
        q_sym = ca.SX.sym("q", point.size1_in(2))
        y_sym = point(w_sym, pp_sym, q_sym)
        jac = ca.jacobian(y_sym, w_sym)
        hess = ca.triu(ca.hessian(ca.dot(mu_sym, y_sym), w_sym)[0])
        point_jac = ca.Function("point_jac", [w_sym, pp_sym, q_sym], [jac.nz[:]])
        point_vjp = ca.Function("point_vjp", [w_sym, pp_sym, q_sym, mu_sym], [ca.jtimes(y_sym, w_sym, mu_sym, True)])
        point_hess = ca.Function("point_hess", [w_sym, pp_sym, q_sym, mu_sym], [hess.nz[:]])
        # φ itself stays an SX function (cheap, and CasADi may differentiate it for its own
        # multiplier bookkeeping); its Jacobian and Hessian, the bulk of the work, are compiled.
        point_jac, point_vjp, point_hess = compiled([point_jac, point_vjp, point_hess], f"{point.name()}_{nw}x{ny}")
        (point_fast,) = compiled([point], f"{point.name()}_{nw}x{ny}_values")
        point_fast_map = point_fast.map(M)

        # scatter patterns (numeric, once)
        jr, jc = jac.sparsity().get_triplet()
        hr, hc = hess.sparsity().get_triplet()
        jr, jc, hr, hc = (np.asarray(v, dtype=np.int64) for v in (jr, jc, hr, hc))
        k = np.arange(M)
        rows_y = (k[:, None] * ny + jr[None, :]).ravel()          # row of vec(Y)
        cols_y = index[jc[:, None], k[None, :]].T.ravel()          # column of z
        jac_y_pattern, jac_y_sum = _scatter(rows_y, cols_y, (ny * M, nz))
        hi = index[hr[:, None], k[None, :]].T.ravel()
        hj = index[hc[:, None], k[None, :]].T.ravel()
        hess_pattern, hess_sum = _scatter(np.minimum(hi, hj), np.maximum(hi, hj), (nz, nz))
        grad_pattern, grad_sum = _scatter(index.T.ravel(), np.zeros(index.size, dtype=np.int64), (nz, 1))

        z = ca.MX.sym("z", nz)
        p = ca.MX.sym("p", n_p)
        lam_f = ca.MX.sym("lam_f")
        ng = linear_a.shape[0]
        lam_g = ca.MX.sym("lam_g", ng)
        W = ca.reshape(z[index.ravel(order="F").tolist()], nw, M)
        P = ca.repmat(point_parameters(p), 1, M)
        A, B = _dm_sparse(linear_a), _dm_sparse(linear_b)
        weights = ca.DM(objective_weights)
        Q = point_data(z, p) if point_data is not None else ca.MX(0, M)
        Y_exact = ca.Function("point_values_exact", [z, p], [ca.vec(point.map(M)(W, P, Q))])
        if numeric_point_parameters is not None and (point_data is None or numeric_point_data is not None):
            gather = index.ravel(order="F")
            nq = point.size1_in(2)

            def evaluate(z_num, p_num):
                w_num = z_num[gather].reshape(M, nw).T
                p_point = np.tile(np.reshape(numeric_point_parameters(p_num), (-1, 1)), (1, M))
                q_num = numeric_point_data(z_num, p_num) if point_data is not None else np.zeros((0, M))
                return ca.vec(point_fast_map(w_num, p_point, q_num.reshape(nq, M)))

            # vec(Y): gather, point data and the compiled φ mapped over the grid
            self._values = MemoizedNumeric("point_values", evaluate, Y_exact)
            Y = ca.reshape(self._values(z, p), ny, M)
        else:
            Y = point.map(M)(W, P, Q)
        g = ca.mtimes(A, z) + ca.mtimes(B, ca.vec(Y))
        f = ca.dot(weights, ca.vec(Y))
        H = _dm_sparse(objective_hessian if objective_hessian is not None else sp.csc_matrix((nz, nz)))
        f = f + 0.5 * ca.dot(z, ca.mtimes(H, z))
        jac_y = ca.MX(jac_y_pattern, ca.mtimes(jac_y_sum, ca.vec(point_jac.map(M)(W, P, Q))))
        jac_g = A + ca.mtimes(B, jac_y)
        # ∇f = Σ_k P_kᵀ (∂φ/∂w)ᵀ w_k, densified: IPOPT reads it as a dense vector
        vjp = point_vjp.map(M)(W, P, Q, ca.reshape(weights, ny, M))
        grad_f = ca.densify(ca.MX(grad_pattern, ca.mtimes(grad_sum, ca.vec(vjp))) + ca.mtimes(H, z))
        mu = ca.reshape(ca.mtimes(B.T, lam_g) + lam_f * weights, ny, M)
        hess = ca.MX(hess_pattern, ca.mtimes(hess_sum, ca.vec(point_hess.map(M)(W, P, Q, mu)))) + lam_f * ca.triu(H)
        self.nlp = {"x": z, "p": p, "f": f, "g": g}
        self.grad_f = ca.Function("nlp_grad_f", [z, p], [f, grad_f], ["x", "p"], ["f", "grad_f_x"])
        self.jac_g = ca.Function("nlp_jac_g", [z, p], [g, jac_g], ["x", "p"], ["g", "jac_g_x"])
        self.hess_lag = ca.Function("nlp_hess_l", [z, p, lam_f, lam_g], [hess],
                                    ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        self.ng = ng

    def options(self):
        """nlpsol options that install the assembled derivatives."""
        # lam_p would need derivatives through the compiled point functions: not wanted
        return {"grad_f": self.grad_f, "jac_g": self.jac_g, "hess_lag": self.hess_lag, "calc_lam_p": False}
