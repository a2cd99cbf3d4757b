"""Benchmark: agent-steps per second of the double-integrator fleet (rk4), against baselines.

One agent-step is one agent advanced by one RK4 step on both axes. The engine
(:func:`shoal.sim.run`, end to end: step grid, formation, integration, outputs) is measured on
random digraphs (mean in-degree 3, K2 = [0.5, 1.0] checked by Theorem 1) with a
rotating-ring formation, beside four baselines run in the same process:

- loop: a straightforward per-agent Python loop of the same protocol and RK4;
- solve_ivp: scipy's RK45 (rtol 1e-8) on the Kronecker closed-loop form (paper Eq. 17), sparse;
- numpy fused: the same RK4 arithmetic as bare numpy on precomputed formation arrays and a
  CSR Laplacian, no framework around it (the limit of numpy);
- fused limit: the same RK4 arithmetic as one minimal numba loop over a CSR edge list on
  precomputed formation arrays, no framework, no batch axis, no divergence checks: the
  practical limit of one core for this arithmetic;
- two-core fused limit: the same minimal loop with its agent loops spread over every core
  (numba prange), the limit of the whole machine; the engine goes parallel only from
  16,000 agent-axes, so below that it is measured against one core's limit.

Every contender runs once untimed first (compilation, caches). The formation arrays of the
two fused baselines are evaluated outside their timed region, so their figures are upper
bounds for what an engine that must evaluate its formation can reach.

Usage: python benchmarks/bench_engine.py [--quick]
Prints a table and a JSON line.
"""

from __future__ import annotations

import functools
import json
import sys
import time

import numba
import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp

from shoal import graph
from shoal.certify import theory
from shoal.formation import formation_from_expressions
from shoal.sim import Fleet, run
from shoal.sim.loop_compiler import compile_twice

DT = 0.01
K1 = np.array([-2.0, -1.2])
K2 = np.array([0.5, 1.0])
#: Steps of precomputed formation values per timed call of the fused baselines.
FUSED_BLOCK = 50


@functools.cache
def case(n: int, seed: int = 0):
    """The fleet of size n: topology, formation, K2 and initial states (shared by every run)."""
    topo = graph.random(n, min(3.0, n - 1), (0.5, 1.5), seed=seed)
    form = formation_from_expressions(
        n, ["5*cos(0.1*t + 2*pi*(i-1)/N)", "5*sin(0.1*t + 2*pi*(i-1)/N)"]
    )
    # A fixed K2, checked by Theorem 1: the Theorem-2 gain scales with 1/Re(lambda_2), which
    # is about 0.002 on these graphs, and its fast modes would make RK4 at dt = 0.01 diverge.
    lam = topo.nonzero_eigenvalues() if n <= 3000 else np.array([topo.lambda2()])
    if not theory.stability(K1, K2, lam).stable:
        raise RuntimeError(f"benchmark gains unstable at N = {n}")
    rng = np.random.default_rng(seed)
    return topo, form, K2, rng.normal(size=(n, 2)), rng.normal(size=(n, 2))


def steps_for(n: int, quick: bool) -> int:
    budget = 2e6 if quick else 2e7
    return int(max(20, min(2000, budget // n)))


def bench_engine(n: int, steps: int) -> float:
    topo, form, k2, x0, v0 = case(n)
    run(
        Fleet(topo, K1, k2, x0, v0), form, duration=2 * DT, dt=DT, output_dt=2 * DT
    )  # warm: compile, separable form
    t_end = steps * DT
    start = time.perf_counter()
    run(Fleet(topo, K1, k2, x0, v0), form, duration=t_end, dt=DT, output_dt=t_end)
    return n * steps / (time.perf_counter() - start)


def _formation_blocks(form, steps: int):
    """Formation (x, v, a) at the step starts, midpoints and ends, in blocks of FUSED_BLOCK."""
    for lo in range(0, steps, FUSED_BLOCK):
        k = np.arange(lo, min(lo + FUSED_BLOCK, steps))
        values = []
        for t in (k * DT, (k + 0.5) * DT, (k + 1) * DT):
            f = form.evaluate(t)
            values += [f.position, f.velocity, f.acceleration]
        yield values


@numba.njit(cache=True, inline="always")
def _limit_accel(x, v, mx, mv, ma, indptr, senders, weights, k1, k2, ex, ev, out):
    n = x.shape[0]
    for i in numba.prange(n):
        for a in range(2):
            ex[i, a] = x[i, a] - mx[i, a]
            ev[i, a] = v[i, a] - mv[i, a]
    for i in numba.prange(n):
        for a in range(2):
            cx = 0.0
            cv = 0.0
            for e in range(indptr[i], indptr[i + 1]):
                j = senders[e]
                cx += weights[e] * (ex[j, a] - ex[i, a])
                cv += weights[e] * (ev[j, a] - ev[i, a])
            out[i, a] = k1[0] * ex[i, a] + k1[1] * ev[i, a] + k2[0] * cx + k2[1] * cv + ma[i, a]


def _limit_rk4_source(
    x, v, h, fx0, fv0, fa0, fxm, fvm, fam, fx1, fv1, fa1, indptr, senders, w, k1, k2
):
    n = x.shape[0]
    ex = np.empty((n, 2))
    ev = np.empty((n, 2))
    xs = np.empty((n, 2))
    vs = np.empty((n, 2))
    d1 = np.empty((n, 2))
    d2 = np.empty((n, 2))
    d3 = np.empty((n, 2))
    d4 = np.empty((n, 2))
    for k in range(fx0.shape[0]):
        _limit_accel(x, v, fx0[k], fv0[k], fa0[k], indptr, senders, w, k1, k2, ex, ev, d1)
        for i in numba.prange(n):
            for a in range(2):
                xs[i, a] = x[i, a] + 0.5 * h * v[i, a]
                vs[i, a] = v[i, a] + 0.5 * h * d1[i, a]
        _limit_accel(xs, vs, fxm[k], fvm[k], fam[k], indptr, senders, w, k1, k2, ex, ev, d2)
        for i in numba.prange(n):
            for a in range(2):
                xs[i, a] = x[i, a] + 0.5 * h * (v[i, a] + 0.5 * h * d1[i, a])
                vs[i, a] = v[i, a] + 0.5 * h * d2[i, a]
        _limit_accel(xs, vs, fxm[k], fvm[k], fam[k], indptr, senders, w, k1, k2, ex, ev, d3)
        for i in numba.prange(n):
            for a in range(2):
                xs[i, a] = x[i, a] + h * (v[i, a] + 0.5 * h * d2[i, a])
                vs[i, a] = v[i, a] + h * d3[i, a]
        _limit_accel(xs, vs, fx1[k], fv1[k], fa1[k], indptr, senders, w, k1, k2, ex, ev, d4)
        for i in numba.prange(n):
            for a in range(2):
                v1 = v[i, a]
                v2 = v1 + 0.5 * h * d1[i, a]
                v3 = v1 + 0.5 * h * d2[i, a]
                v4 = v1 + h * d3[i, a]
                x[i, a] += h / 6.0 * (v1 + 2.0 * v2 + 2.0 * v3 + v4)
                v[i, a] += h / 6.0 * (d1[i, a] + 2.0 * d2[i, a] + 2.0 * d3[i, a] + d4[i, a])


#: The minimal loop on one core, and spread over every core (the whole machine's limit).
_limit_rk4, _limit_rk4_parallel = compile_twice(_limit_rk4_source, "bench_limit_rk4")


def bench_fused_limit(n: int, steps: int, kernel=None) -> float:
    kernel = _limit_rk4 if kernel is None else kernel
    topo, form, k2, x0, v0 = case(n)
    receivers, senders, weights = topo.edges
    order = np.argsort(receivers, kind="stable")
    indptr = np.searchsorted(receivers[order], np.arange(n + 1)).astype(np.int64)
    senders = np.ascontiguousarray(senders[order], dtype=np.int64)
    weights = np.ascontiguousarray(weights[order], dtype=float)
    x, v = x0.copy(), v0.copy()
    warm = next(_formation_blocks(form, 1))
    kernel(x.copy(), v.copy(), DT, *warm, indptr, senders, weights, K1, k2)
    elapsed = 0.0
    for values in _formation_blocks(form, steps):
        start = time.perf_counter()
        kernel(x, v, DT, *values, indptr, senders, weights, K1, k2)
        elapsed += time.perf_counter() - start
    return n * steps / elapsed


def bench_fused_limit_parallel(n: int, steps: int) -> float:
    return bench_fused_limit(n, steps, _limit_rk4_parallel)


def bench_numpy_fused(n: int, steps: int) -> float:
    topo, form, k2, x0, v0 = case(n)
    lap = sp.csr_array(topo.laplacian())
    k11, k12 = K1
    k21, k22 = k2

    def accel(x, v, mx, mv, ma):
        ex, ev = x - mx, v - mv
        return k11 * ex + k12 * ev - k21 * (lap @ ex) - k22 * (lap @ ev) + ma

    x, v = x0.copy(), v0.copy()
    elapsed = 0.0
    for values in _formation_blocks(form, steps):
        fx0, fv0, fa0, fxm, fvm, fam, fx1, fv1, fa1 = values
        start = time.perf_counter()
        for k in range(fx0.shape[0]):
            k1v = accel(x, v, fx0[k], fv0[k], fa0[k])
            k1x = v
            k2x = v + 0.5 * DT * k1v
            k2v = accel(x + 0.5 * DT * k1x, k2x, fxm[k], fvm[k], fam[k])
            k3x = v + 0.5 * DT * k2v
            k3v = accel(x + 0.5 * DT * k2x, k3x, fxm[k], fvm[k], fam[k])
            k4x = v + DT * k3v
            k4v = accel(x + DT * k3x, k4x, fx1[k], fv1[k], fa1[k])
            x = x + DT / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v = v + DT / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        elapsed += time.perf_counter() - start
    return n * steps / elapsed


def bench_loop(n: int, steps: int) -> float:
    topo, form, k2, x0, v0 = case(n)
    receivers, senders, weights = topo.edges
    neighbours = [[] for _ in range(n)]
    for r, s, w in zip(receivers.tolist(), senders.tolist(), weights.tolist(), strict=True):
        neighbours[r].append((s, w))
    k11, k12 = K1
    k21, k22 = k2

    def accel(x, v, m):
        out = np.zeros((n, 2))
        for i in range(n):
            for axis in range(2):
                ex = x[i][axis] - m.position[i, axis]
                ev = v[i][axis] - m.velocity[i, axis]
                cx = cv = 0.0
                for j, w in neighbours[i]:
                    cx += w * ((x[j][axis] - m.position[j, axis]) - ex)
                    cv += w * ((v[j][axis] - m.velocity[j, axis]) - ev)
                out[i, axis] = k11 * ex + k12 * ev + k21 * cx + k22 * cv + m.acceleration[i, axis]
        return out

    x, v = x0.copy(), v0.copy()
    start = time.perf_counter()
    for k in range(steps):
        t0 = k * DT
        m0, mm, m1 = form.evaluate(t0), form.evaluate(t0 + DT / 2), form.evaluate(t0 + DT)
        k1v = accel(x, v, m0)
        k1x = v
        k2x = v + 0.5 * DT * k1v
        k2v = accel(x + 0.5 * DT * k1x, k2x, mm)
        k3x = v + 0.5 * DT * k2v
        k3v = accel(x + 0.5 * DT * k2x, k3x, mm)
        k4x = v + DT * k3v
        k4v = accel(x + DT * k3x, k4x, m1)
        x = x + DT / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + DT / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return n * steps / (time.perf_counter() - start)


def bench_solve_ivp(n: int, steps: int) -> float:
    topo, form, k2, x0, v0 = case(n)
    lap = sp.csr_array(topo.laplacian())
    eye = sp.identity(n, format="csr")
    A = theory.center_matrix(K1)
    b2k1 = np.array([[0.0, 0.0], [K1[0], K1[1]]])
    b2k2 = np.array([[0.0, 0.0], [k2[0], k2[1]]])
    # per axis, theta = [x_1, v_1, ..., x_N, v_N] (paper Eq. 17)
    closed = sp.csr_array(sp.kron(eye, A) - sp.kron(lap, b2k2))
    forcing = sp.csr_array(sp.kron(eye, b2k1) - sp.kron(lap, b2k2))

    def rhs(t, y):
        f = form.evaluate(t)
        out = np.empty_like(y)
        for axis in range(2):
            th = y[axis::2]
            m = np.empty(2 * n)
            m[0::2], m[1::2] = f.position[:, axis], f.velocity[:, axis]
            d = closed @ th - forcing @ m
            d[1::2] += f.acceleration[:, axis]
            out[axis::2] = d
        return out

    y0 = np.empty(4 * n)
    theta = np.empty((2 * n, 2))
    theta[0::2], theta[1::2] = x0, v0
    y0[0::2], y0[1::2] = theta[:, 0], theta[:, 1]
    start = time.perf_counter()
    solve_ivp(rhs, (0.0, steps * DT), y0, method="RK45", rtol=1e-8, atol=1e-10)
    return n * steps / (time.perf_counter() - start)


def best(func, n: int, steps: int, repeats: int) -> float:
    """The best of ``repeats`` timings (the least disturbed by other work on the machine)."""
    return max(func(n, steps) for _ in range(repeats))


def main() -> None:
    quick = "--quick" in sys.argv
    sizes = [5, 100, 1000, 10_000] if quick else [5, 100, 1000, 10_000, 100_000]
    repeats = 1 if quick else 3
    rows = []
    for n in sizes:
        steps = steps_for(n, quick)
        row = {
            "N": n,
            "steps": steps,
            "engine": best(bench_engine, n, steps, repeats),
            "fused_limit": best(bench_fused_limit, n, steps, repeats),
            "fused_limit_2core": best(bench_fused_limit_parallel, n, steps, repeats),
            "numpy_fused": bench_numpy_fused(n, steps),
        }
        if n <= 10_000:
            row["loop"] = bench_loop(n, max(2, min(steps, 20_000 // n)))
        if n <= 10_000:
            row["solve_ivp"] = bench_solve_ivp(n, steps)
        rows.append(row)
    nan = float("nan")
    print(
        f"{'N':>7} {'engine':>10} {'limit':>10} {'limit2':>10} {'numpy':>10} {'loop':>10}"
        f" {'solve_ivp':>10} {'eng/loop':>9} {'eng/limit':>9} {'eng/limit2':>10}"
    )
    for r in rows:
        loop = r.get("loop", nan)
        print(
            f"{r['N']:>7} {r['engine']:10.3g} {r['fused_limit']:10.3g}"
            f" {r['fused_limit_2core']:10.3g} {r['numpy_fused']:10.3g}"
            f" {loop:10.3g} {r.get('solve_ivp', nan):10.3g} {r['engine'] / loop:8.0f}x"
            f" {r['engine'] / r['fused_limit']:9.2f} {r['engine'] / r['fused_limit_2core']:10.2f}"
        )
    print("agent-steps per second (one agent, one RK4 step, both axes), best of", repeats)
    print(json.dumps({"benchmark": "engine", "agent_steps_per_second": rows}))


if __name__ == "__main__":
    main()
