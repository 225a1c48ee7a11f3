"""The collocation NLP's assembled derivatives are CasADi's own, and the schemes' defects and
quadratures are exact to their stated degree."""
import casadi as ca
import pytest
import numpy as np
import scipy.sparse as sp

from evtol_planner.ocp.transcriptions import HERMITE_SIMPSON, TRAPEZOIDAL
from evtol_planner.ocp.separable import SeparableNLP


def test_separable_derivatives_equal_automatic_differentiation():
    """A random partially separable NLP with a shared variable (like T) and a quadratic term:
    the scattered Jacobian, gradient and Hessian equal CasADi's AD of the same f, g."""
    rng = np.random.default_rng(3)
    w, pp, q = ca.SX.sym("w", 3), ca.SX.sym("pp", 1), ca.SX.sym("q", 1)
    y = ca.vertcat(w[0] * w[1] * w[2], ca.sin(w[0]) * pp * q, w[2] ** 3 * w[1] + ca.exp(w[1] * w[0]))
    point = ca.Function("toy_point", [w, pp, q], [y])
    M, nz = 5, 1 + 2 * 5
    index = np.array([[0] * M, list(range(1, 1 + M)), list(range(1 + M, 1 + 2 * M))])
    A = sp.random(7, nz, density=0.4, random_state=1)
    B = sp.random(7, 3 * M, density=0.4, random_state=2)
    weights = rng.normal(size=3 * M)
    H = sp.random(nz, nz, density=0.2, random_state=4)
    H = sp.csc_matrix(H + H.T)          # a quadratic term ½ zᵀ H z (the regularization's form)
    nlp = SeparableNLP(point, index, nz, 1, A, B, weights, lambda p: p,
                       point_data=lambda z, p: ca.DM(rng.normal(size=(1, M))), objective_hessian=H)
    z, p = nlp.nlp["x"], nlp.nlp["p"]
    lam_f, lam_g = ca.MX.sym("lf"), ca.MX.sym("lg", 7)
    lagrangian = lam_f * nlp.nlp["f"] + ca.dot(lam_g, nlp.nlp["g"])
    reference = ca.Function("ref", [z, p, lam_f, lam_g],
                            [ca.jacobian(nlp.nlp["g"], z), ca.gradient(nlp.nlp["f"], z),
                             ca.triu(ca.hessian(lagrangian, z)[0])])
    z0, p0, lg0 = rng.normal(size=nz), [1.3], rng.normal(size=7)
    jac_ref, grad_ref, hess_ref = (np.array(v) for v in reference(z0, p0, 0.7, lg0))
    assert np.allclose(np.array(nlp.jac_g(z0, p0)[1]), jac_ref, rtol=1e-12, atol=1e-12)
    assert np.allclose(np.array(nlp.grad_f(z0, p0)[1]).ravel(), grad_ref.ravel(), rtol=1e-12, atol=1e-12)
    assert np.allclose(np.array(nlp.hess_lag(z0, p0, 0.7, lg0)), hess_ref, rtol=1e-12, atol=1e-12)
    assert np.abs(hess_ref).max() > 0.1     # the check is not vacuous
    # the numeric path (compiled φ and ∂φ/∂w evaluated once per iterate, ∇f from the same
    # Jacobians): the same values
    q_fixed = rng.normal(size=(1, M))
    numeric = SeparableNLP(point, index, nz, 1, A, B, weights, lambda p: p, point_data=lambda z, p: ca.DM(q_fixed),
                           numeric_point_parameters=lambda p: p, numeric_point_data=lambda z, p: q_fixed)
    exact = SeparableNLP(point, index, nz, 1, A, B, weights, lambda p: p, point_data=lambda z, p: ca.DM(q_fixed))
    for fn in ("jac_g", "grad_f"):
        for a, b in zip(getattr(numeric, fn)(z0, p0), getattr(exact, fn)(z0, p0)):
            assert np.allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)
    z1 = z0 + 0.1       # a new iterate: nothing stale from the memo
    for a, b in zip(numeric.grad_f(z1, p0), exact.grad_f(z1, p0)):
        assert np.allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)


def test_hermite_simpson_defects_vanish_on_cubics_and_trapezoid_on_lines():
    """The defect coefficients are exact for the polynomial degree each scheme claims: cubic
    trajectories (HS) and quadratic ones (trapezoid: ẋ linear), and not one degree higher."""
    h = 0.7

    def residuals(scheme, coeffs):
        x = np.polynomial.Polynomial(coeffs)
        stride, defects = scheme.points_per_interval, scheme.defects
        t = np.linspace(0.3, 0.3 + h, stride + 1)
        X, y = x(t), h * x.deriv()(t) / 2
        return [sum(c * X[o] for o, c in st) + sum(c * y[o] for o, c in yt) for st, yt in defects]

    assert np.allclose(residuals(HERMITE_SIMPSON, [0.4, -1.2, 2.5, 3.1]), 0.0, atol=1e-13)
    assert np.abs(residuals(HERMITE_SIMPSON, [0, 0, 0, 0, 1.0])).max() > 1e-4
    assert np.allclose(residuals(TRAPEZOIDAL, [0.4, -1.2, 0.9]), 0.0, atol=1e-13)
    assert np.abs(residuals(TRAPEZOIDAL, [0, 0, 0, 1.0])).max() > 1e-3


def test_quadrature_weights_integrate_their_degree_exactly():
    n = 6
    for scheme, tau, degree in ((TRAPEZOIDAL, np.linspace(0, 1, n + 1), 1),
                                (HERMITE_SIMPSON, np.linspace(0, 1, 2 * n + 1), 3)):
        assert np.array_equal(scheme.evaluation_fractions(n), tau)
        w = scheme.quadrature_weights(n) / n
        assert len(w) == len(tau)
        for d in range(degree + 1):
            assert np.dot(w, tau**d) == pytest.approx(1 / (d + 1), rel=1e-12)
        assert abs(np.dot(w, tau ** (degree + 1)) - 1 / (degree + 2)) > 1e-7
