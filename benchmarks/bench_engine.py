"""Benchmark: agent-steps per second of the double-integrator fleet (rk4), against baselines.

One agent-step is one agent advanced by one RK4 step on both axes. The engine (shoal.sim.run)
is measured on random digraphs (mean in-degree 3, K2 = [0.5, 1.0] checked by Theorem 1) with a rotating-pentagon
formation, beside three baselines run in the same process:

- loop: a straightforward per-agent Python loop of the same protocol and RK4;
- solve_ivp: scipy's RK45 on the Kronecker closed-loop form (paper Eq. 17), sparse;
- fused: the same RK4 arithmetic as bare numpy on precomputed formation arrays and a CSR
  Laplacian, with no framework around it (the practical limit of numpy here).

Usage: python benchmarks/bench_engine.py [--quick]
Prints a table and a JSON line.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp

from shoal import graph, theory
from shoal.formation import formation_from_expressions
from shoal.sim import run

DT = 0.01
K1 = np.array([-2.0, -1.2])
K2 = np.array([0.5, 1.0])


def case(n: int, seed: int = 0):
    topo = graph.random(n, min(3.0, n - 1), (0.5, 1.5), seed=seed)
    form = formation_from_expressions(
        n, ["5*cos(0.1*t + 2*pi*(i-1)/N)", "5*sin(0.1*t + 2*pi*(i-1)/N)"]
    )
    # A fixed K2, checked by Theorem 1: the Theorem-2 gain scales with 1/Re(lambda_2), which
    # is about 0.002 on these graphs, and its fast modes would make RK4 at dt = 0.01 diverge.
    k2 = K2
    lam = topo.nonzero_eigenvalues() if n <= 3000 else np.array([topo.lambda2()])
    if not theory.stability(K1, k2, lam).stable:
        raise RuntimeError(f"benchmark gains unstable at N = {n}")
    rng = np.random.default_rng(seed)
    return topo, form, k2, rng.normal(size=(n, 2)), rng.normal(size=(n, 2))


def steps_for(n: int, quick: bool) -> int:
    budget = 2e6 if quick else 2e7
    return int(max(20, min(2000, budget // n)))


def bench_engine(n: int, steps: int) -> float:
    topo, form, k2, x0, v0 = case(n)
    t_end = steps * DT
    start = time.perf_counter()
    run(topo, form, K1, k2, x0, v0, t_end, DT, t_end)
    return n * steps / (time.perf_counter() - start)


def bench_fused(n: int, steps: int) -> float:
    topo, form, k2, x0, v0 = case(n)
    lap = sp.csr_array(topo.laplacian())
    t = np.arange(steps + 1) * DT
    mids = t[:-1] + DT / 2
    # formation values precomputed outside the timed region (the limit has no formation cost)
    fa, fm = form.evaluate(t), form.evaluate(mids)
    k11, k12 = K1
    k21, k22 = k2

    def accel(x, v, mx, mv, ma):
        ex, ev = x - mx, v - mv
        return k11 * ex + k12 * ev - k21 * (lap @ ex) - k22 * (lap @ ev) + ma

    x, v = x0.copy(), v0.copy()
    start = time.perf_counter()
    for k in range(steps):
        a0 = (fa.position[k], fa.velocity[k], fa.acceleration[k])
        am = (fm.position[k], fm.velocity[k], fm.acceleration[k])
        a1 = (fa.position[k + 1], fa.velocity[k + 1], fa.acceleration[k + 1])
        k1v = accel(x, v, *a0)
        k1x = v
        k2x = v + 0.5 * DT * k1v
        k2v = accel(x + 0.5 * DT * k1x, k2x, *am)
        k3x = v + 0.5 * DT * k2v
        k3v = accel(x + 0.5 * DT * k2x, k3x, *am)
        k4x = v + DT * k3v
        k4v = accel(x + DT * k3x, k4x, *a1)
        x = x + DT / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + DT / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return n * steps / (time.perf_counter() - start)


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


def main() -> None:
    quick = "--quick" in sys.argv
    sizes = [5, 100, 1000, 10_000] if quick else [5, 100, 1000, 10_000, 100_000]
    rows = []
    for n in sizes:
        steps = steps_for(n, quick)
        row = {
            "N": n,
            "steps": steps,
            "engine": bench_engine(n, steps),
            "fused": bench_fused(n, steps),
        }
        if n <= 1000:
            row["loop"] = bench_loop(n, max(5, min(steps, 20_000 // n)))
        if n <= 10_000:
            row["solve_ivp"] = bench_solve_ivp(n, steps)
        rows.append(row)
    print(
        f"{'N':>7} {'engine':>12} {'fused':>12} {'loop':>12} {'solve_ivp':>12}  engine/loop  engine/fused"
    )
    for r in rows:
        loop, ivp = r.get("loop"), r.get("solve_ivp")
        print(
            f"{r['N']:>7} {r['engine']:12.3g} {r['fused']:12.3g} {loop or float('nan'):12.3g} "
            f"{ivp or float('nan'):12.3g}  {r['engine'] / loop if loop else float('nan'):10.1f}x "
            f"{r['engine'] / r['fused']:11.2f}"
        )
    print("agent-steps per second (one agent, one RK4 step, both axes)")
    print(json.dumps({"agent_steps_per_second": rows}))


if __name__ == "__main__":
    main()
