import warnings

import numpy as np
import pytest
import scipy.linalg as sla

from shoal import graph
from shoal.certify import center, theory
from shoal.certify import feasibility as formation_feasibility
from shoal.errors import ScenarioError
from shoal.formation import figure_eight, formation_from_expressions


def test_theorem2_reproduces_paper_sim1_gain():
    gain = theory.theorem2_gain([-2.0, -1.2], graph.cycle(5).re_lambda2())
    assert np.round(gain.K2, 4).tolist() == [0.3416, 0.7330]
    assert gain.riccati_residual < 1e-12
    assert np.all(np.linalg.eigvalsh(gain.P) > 0)


def test_complex_hurwitz_test_agrees_with_eigenvalues_on_10000_cases(rng):
    n = 10_000
    k1 = rng.uniform(-5, 5, size=(n, 2))
    k2 = rng.uniform(-5, 5, size=(n, 2))
    lam = rng.uniform(0, 4, n) + 1j * rng.uniform(-3, 3, n)
    agree = 0
    stable_count = 0
    for a, b, z in zip(k1, k2, lam, strict=True):
        c1, c2 = theory.hurwitz_conditions(a, b, z)
        by_eig = theory.subsystem_max_real_part(a, b, np.array([z]))[0] < 0
        agree += bool((c1 > 0 and c2 > 0) == by_eig)
        stable_count += by_eig
    assert agree == n
    assert 0.05 * n < stable_count < 0.95 * n  # both verdicts well represented


def test_stability_raises_never_on_random_gains_and_counts_match(rng):
    lam = graph.random(30, 3, (0.5, 2), seed=2).nonzero_eigenvalues()
    for _ in range(200):
        k1, k2 = rng.uniform(-4, 4, 2), rng.uniform(-4, 4, 2)
        rep = theory.stability(k1, k2, lam)
        assert rep.stable == bool(np.all(rep.max_real_part < 0))


def test_k1_from_modes_round_trip_and_paper_modes():
    k1 = theory.k1_from_modes([-0.6 + 1.2806248474865698j, -0.6 - 1.2806248474865698j])
    assert np.allclose(k1, [-2.0, -1.2])
    modes = theory.center_modes([-0.25, 0.0])
    assert np.allclose(sorted(modes.imag), [-0.5, 0.5]) and np.allclose(modes.real, 0)
    assert np.allclose(
        sorted(theory.center_modes([3.0, 1.2]).real), [-1.233030, 2.433030], atol=1e-6
    )
    with pytest.raises(ScenarioError, match="conjugate"):
        theory.k1_from_modes([1j, 2j])


def test_unstable_modes_warn():
    with pytest.warns(theory.UnstableCenterWarning, match="diverges"):
        theory.k1_from_modes([0.5, -1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        theory.k1_from_modes([-0.5, -1.0])


@pytest.mark.parametrize("seed", range(5))
def test_theorem2_gain_gives_common_lyapunov_matrix(seed):
    topo = graph.random(25, 2.0, (0.3, 2.0), seed=seed)
    k1 = [-1.0 - seed, -0.5 * (seed + 1)]
    gain = theory.theorem2_gain(k1, topo.re_lambda2())
    lam = topo.nonzero_eigenvalues()
    assert np.all(theory.lyapunov_margins(k1, gain.K2, gain.P, lam) < 0)
    assert theory.stability(k1, gain.K2, lam).stable


def test_centre_matches_closed_form_for_ramp_formation(rng):
    # m_x = d_i + a t, m_v = a: the forcing is linear in s and the integral has a closed form.
    n = 4
    k1 = np.array([-2.0, -3.0])  # modes -1, -2
    A = theory.center_matrix(k1)
    d = rng.normal(size=n)
    a = 0.7
    form = formation_from_expressions(n, ["d + a*t"], parameters={"d": d.tolist(), "a": a})
    topo = graph.random(n, 2.0, (0.5, 1.5), seed=4)
    u = topo.left_null_vector()
    x0, v0 = rng.normal(size=(n, 1)), rng.normal(size=(n, 1))
    t = np.linspace(0, 7, 15)
    cx, cv = center.formation_center(t, x0, v0, form, k1, u)
    # f(s) = m_v' - k11 m_x - k12 m_v = alpha + beta s
    dbar = u @ d
    alpha = -k1[0] * dbar - k1[1] * a
    beta = -k1[0] * a
    Ai = np.linalg.inv(A)
    b2 = np.array([0.0, 1.0])
    for k, tk in enumerate(t):
        e = sla.expm(A * tk)
        theta_bar = e @ np.array([u @ x0[:, 0], u @ v0[:, 0]])
        theta_bar += (Ai @ (e - np.eye(2))) @ b2 * alpha
        theta_bar += (Ai @ Ai @ (e - np.eye(2)) - Ai * tk) @ b2 * beta
        expected = theta_bar - np.array([dbar + a * tk, a])
        assert cx[k, 0] == pytest.approx(expected[0], abs=1e-12)
        assert cv[k, 0] == pytest.approx(expected[1], abs=1e-12)


def test_centre_across_breakpoints_matches_fine_convolution():
    form = figure_eight()
    topo = graph.cycle(5)
    u = topo.left_null_vector()
    k1 = [-2.0, -1.2]
    A = theory.center_matrix(k1)
    zeros = np.zeros((5, 2))
    t_end = 8.0  # after the first breakpoint 2 pi / (5 omega) = 5.872 s
    cx, _ = center.formation_center(np.array([t_end]), zeros, zeros, form, k1, u)
    s = np.linspace(0, t_end, 200_001)
    mid = 0.5 * (s[1:] + s[:-1])
    st = form.evaluate(mid)
    f = np.einsum("j,tjk->tk", u, st.acceleration - k1[0] * st.position - k1[1] * st.velocity)
    kernel = sla.expm(A[None] * (t_end - mid)[:, None, None])[:, 0, 1]
    integral = (kernel[:, None] * f).sum(axis=0) * (s[1] - s[0])
    mean_m = u @ form.evaluate(t_end).position
    # midpoint rule error ~ h^2 |f''| t / 24 ~ 1e-10, plus one jump per breakpoint ~ h^2
    assert np.allclose(cx[0], integral - mean_m, atol=1e-7)


def test_feasibility_of_common_mismatch_is_exact():
    topo = graph.cycle(5)
    # velocity off by the same function for every agent: feasible (only the centre moves)
    form = formation_from_expressions(5, ["sin(t) + i"], ["cos(t) + 0.3*t"])
    rep = formation_feasibility.feasibility(form, topo, 60)
    assert rep.feasible and rep.method == "symbolic" and rep.max_residual == 0


def test_feasibility_residual_of_agent_dependent_mismatch():
    topo = graph.cycle(5)
    form = formation_from_expressions(5, ["sin(t)"], ["cos(t) + 0.1*i"])
    rep = formation_feasibility.feasibility(form, topo, 60)
    assert not rep.feasible and rep.method == "sampled"
    # neighbours differ by 0.1 except the pair (1 hears 5): 0.4
    assert rep.max_residual == pytest.approx(0.4, abs=1e-9)
    assert rep.worst[:2] == (0, 4)


def test_decaying_mismatch_is_feasible_on_final_window():
    form = formation_from_expressions(3, ["0*t"], ["i*exp(-t)"])
    rep = formation_feasibility.feasibility(form, graph.cycle(3), 60)
    assert rep.feasible and rep.max_residual < 1e-18


def test_centre_prefix_scan_equals_the_interval_by_interval_recursion():
    # the vectorised scan that propagates the Lemma-5 centre, against the plain loop
    from shoal.certify.center import _affine_prefix_scan

    rng = np.random.default_rng(5)
    steps = np.eye(2) + 0.05 * rng.standard_normal((777, 2, 2))
    offsets = rng.standard_normal((777, 3, 2))
    through, offset = _affine_prefix_scan(steps, offsets)
    y0 = rng.standard_normal((4, 3, 2))
    y = y0.copy()
    for k in range(777):
        y = y @ steps[k].T + offsets[k]
        scanned = np.einsum("...ad,ed->...ae", y0, through[k]) + offset[k]
        assert np.abs(scanned - y).max() <= 1e-12 * (1.0 + np.abs(y).max()), k
