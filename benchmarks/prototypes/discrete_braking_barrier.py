"""Prototype for issue 23 (not part of shoal): a barrier over each vehicle's own braking.

Not built into the engine: this is the experiment behind the closing note of 2026-12-22,
kept so that the next step starts from code, not from a description. Usage:
``python benchmarks/prototypes/discrete_braking_barrier.py RUNS [FIRST_SEED]``.

Why. The filter shoal ships (docs/safety.md) splits each pair's barrier row into two halves;
a vehicle squeezed between closing neighbours cannot keep all its halves under its
acceleration box, and two such vehicles side by side leave their pair uncovered (13 of 2000
packed starts went below D). Here each vehicle's rows are written relative to a command
it can always take, its own braking, so every vehicle's QP is feasible by construction and
no pair is ever uncovered.

The model. Commands are held over each step dt (a sampled filter, once per step). The
braking policy is u = -min(a, s/dt) vhat (a vehicle stops exactly at a step's end, never
reverses). From a state (p, v) its path is braking at a for floor(s/(a dt)) steps, one step
at the rest, then at rest: three pieces, each quadratic in t. The barrier is

    h(x) = min_{t >= 0} |p_i(t) - p_j(t)| - D      (both vehicles following the policy),

found exactly (the cubic d/dt |d|^2 = 0 on every piece of the pair, and the breakpoints).
One held step of the policy lands on a state whose path is the tail of x's, so h never
decreases under braking (the tail property; counted below, never failed). Vehicle i's row,
at the braked next state x^b (both vehicles braking for the step), is

    g_i . (u_i - b_i) >= -(h(x^b) - (1 - gain dt) h(x)) / 2,   g_i = d h(x_{k+1}) / d u_i,

(g_i by the envelope theorem at every local minimum within eps of the least, by central
differences in u at the fixed minimiser). u_i = b_i keeps every row of vehicle i whatever
the others do, and the two halves add up to h(x_{k+1}) >= (1 - gain dt) h(x_k), up to the
linearisation's second-order rest (about 1e-8 m here).

The continuous-time version of the same barrier (rows on dh/dt) fails at rest: the
barrier's gradient in the velocity vanishes there (relative degree 2 at v = 0), and a held
command lets a pair creep together by about u dt^2 / 2 a step (least 0.274 m after clear on
5 runs). So do rows at the braked next state if the braking model stops mid-step while the
held command reverses the vehicle (3e-5 m a step at speeds below a dt; least 0.343 m).

The nominal here is not shoal's protocol: each vehicle flies a PD law (gains 1, 1.5,
clipped to the box) to a goal in a 1 m lattice dealt at random, so paths cross the crowd.
Starts as docs/safety.md's packed starts: 8-20 vehicles in 5 m x 5 m, 0.5 m/s in random
directions, D = 0.4 m, a = 1 m/s^2, gain 5, dt = 0.01, 30 s, every pair sensed.

Measured on seeds 0-999 (2026-12-22, about 1.6 s a run on one core):
- no infeasible QP and no failure of the tail property, in any run;
- 2 runs went below D after every pair was clear, by 1.0e-6 m and 1.6e-6 m (seeds 630,
  816): the linearisation across a kink of the braking path (the count of full braking
  steps changes with the command). With the barrier's distance 1e-5 m above D both keep D
  (8-10 um above it);
- 11 runs never clear: a start inside D is only kept from getting worse here;
- 759 reached their goals within 0.05 m in 30 s (the rest are slowed or held by the crowd:
  the barrier is conservative, and deadlocks were not looked for).
"""

import math
import sys
import time

import numpy as np
from numba import njit

from shoal.sim.safety_qp import solve_qp


@njit(cache=True)
def pieces(p, v, a, dt, out):
    """The path's pieces: rows [start, end, c0x, c0y, c1x, c1y, c2x, c2y]; returns how many."""
    s = math.hypot(v[0], v[1])
    if s == 0.0:
        out[0, 0], out[0, 1] = 0.0, 1e300
        out[0, 2], out[0, 3] = p[0], p[1]
        out[0, 4:8] = 0.0
        return 1
    ux, uy = v[0] / s, v[1] / s
    full = math.floor(s / (a * dt) + 1e-12)
    t1 = full * dt
    rest = max(s - a * t1, 0.0)
    k = 0
    if t1 > 0:
        out[k, 0], out[k, 1] = 0.0, t1
        out[k, 2], out[k, 3] = p[0], p[1]
        out[k, 4], out[k, 5] = v[0], v[1]
        out[k, 6], out[k, 7] = -0.5 * a * ux, -0.5 * a * uy
        k += 1
    P1x = p[0] + v[0] * t1 - 0.5 * a * ux * t1 * t1
    P1y = p[1] + v[1] * t1 - 0.5 * a * uy * t1 * t1
    end = t1
    if rest > 0:
        r = rest / dt
        V1x, V1y = rest * ux, rest * uy
        out[k, 0], out[k, 1] = t1, t1 + dt
        out[k, 6], out[k, 7] = -0.5 * r * ux, -0.5 * r * uy
        out[k, 4], out[k, 5] = V1x + r * ux * t1, V1y + r * uy * t1
        out[k, 2] = P1x - V1x * t1 - 0.5 * r * ux * t1 * t1
        out[k, 3] = P1y - V1y * t1 - 0.5 * r * uy * t1 * t1
        k += 1
        P1x += 0.5 * rest * ux * dt
        P1y += 0.5 * rest * uy * dt
        end = t1 + dt
    out[k, 0], out[k, 1] = end, 1e300
    out[k, 2], out[k, 3] = P1x, P1y
    out[k, 4:8] = 0.0
    return k + 1


@njit(cache=True)
def position(pc, m, t):
    for k in range(m):
        if t <= pc[k, 1] or k == m - 1:
            return (
                pc[k, 2] + pc[k, 4] * t + pc[k, 6] * t * t,
                pc[k, 3] + pc[k, 5] * t + pc[k, 7] * t * t,
            )
    return 0.0, 0.0


@njit(cache=True)
def cubic_roots(c3, c2, c1, c0, out):
    scale = max(abs(c3), abs(c2), abs(c1), abs(c0))
    if scale == 0.0:
        return 0
    if abs(c3) <= 1e-13 * scale:
        if abs(c2) <= 1e-13 * scale:
            if abs(c1) <= 1e-13 * scale:
                return 0
            out[0] = -c0 / c1
            return 1
        disc = c1 * c1 - 4 * c2 * c0
        if disc < 0:
            return 0
        r = math.sqrt(disc)
        out[0] = (-c1 + r) / (2 * c2)
        out[1] = (-c1 - r) / (2 * c2)
        return 2
    a, b, c = c2 / c3, c1 / c3, c0 / c3
    q = (a * a - 3 * b) / 9
    r = (2 * a**3 - 9 * a * b + 27 * c) / 54
    if r * r < q**3:
        th = math.acos(max(-1.0, min(1.0, r / math.sqrt(q**3))))
        sq = -2 * math.sqrt(q)
        out[0] = sq * math.cos(th / 3) - a / 3
        out[1] = sq * math.cos((th + 2 * math.pi) / 3) - a / 3
        out[2] = sq * math.cos((th - 2 * math.pi) / 3) - a / 3
        k = 3
    else:
        A = -math.copysign((abs(r) + math.sqrt(r * r - q**3)) ** (1 / 3), r)
        B = q / A if A != 0 else 0.0
        out[0] = A + B - a / 3
        k = 1
    for m in range(k):
        t = out[m]
        for _ in range(4):
            f = ((c3 * t + c2) * t + c1) * t + c0
            df = (3 * c3 * t + 2 * c2) * t + c1
            if df == 0:
                break
            t -= f / df
        out[m] = t
    return k


@njit(cache=True)
def minima(pa, ma, pb, mb, ts):
    """Candidate times of local minima of |d| (interior roots and breakpoints)."""
    n = 0
    bounds = np.empty(8)
    nb = 0
    bounds[nb] = 0.0
    nb += 1
    for pc, m in ((pa, ma), (pb, mb)):
        for k in range(m - 1):
            bounds[nb] = pc[k, 1]
            nb += 1
    bounds[:nb].sort()
    roots = np.empty(3)
    for q in range(nb):
        ts[n] = bounds[q]
        n += 1
    for q in range(nb):
        lo = bounds[q]
        hi = bounds[q + 1] if q + 1 < nb else lo + 1e6
        if hi <= lo:
            continue
        mid = 0.5 * (lo + hi) if q + 1 < nb else lo + 1.0
        ka = 0
        while ka < ma - 1 and mid > pa[ka, 1]:
            ka += 1
        kb = 0
        while kb < mb - 1 and mid > pb[kb, 1]:
            kb += 1
        c0x, c0y = pa[ka, 2] - pb[kb, 2], pa[ka, 3] - pb[kb, 3]
        c1x, c1y = pa[ka, 4] - pb[kb, 4], pa[ka, 5] - pb[kb, 5]
        c2x, c2y = pa[ka, 6] - pb[kb, 6], pa[ka, 7] - pb[kb, 7]
        k = cubic_roots(
            2 * (c2x * c2x + c2y * c2y),
            3 * (c1x * c2x + c1y * c2y),
            2 * (c0x * c2x + c0y * c2y) + c1x * c1x + c1y * c1y,
            c0x * c1x + c0y * c1y,
            roots,
        )
        for m in range(k):
            if lo < roots[m] < hi and n < ts.shape[0]:
                ts[n] = roots[m]
                n += 1
    return n


@njit(cache=True)
def pair_h(pi, vi, pj, vj, a, dt, D, ts, hs, bufa, bufb):
    ma = pieces(pi, vi, a, dt, bufa)
    mb = pieces(pj, vj, a, dt, bufb)
    n = minima(bufa, ma, bufb, mb, ts)
    h = 1e300
    for q in range(n):
        xa, ya = position(bufa, ma, ts[q])
        xb, yb = position(bufb, mb, ts[q])
        hs[q] = math.hypot(xa - xb, ya - yb) - D
        h = min(h, hs[q])
    return h, n


@njit(cache=True)
def held(p, v, u, dt, out_p, out_v):
    out_p[0] = p[0] + v[0] * dt + 0.5 * u[0] * dt * dt
    out_p[1] = p[1] + v[1] * dt + 0.5 * u[1] * dt * dt
    out_v[0] = v[0] + u[0] * dt
    out_v[1] = v[1] + u[1] * dt


@njit(cache=True)
def jac_u(p, v, b, dt, a, t, buf):
    """d p(t; held(x, u)) / d u at u = b, by central differences at fixed t."""
    J = np.empty((2, 2))
    e = 1e-6
    q = np.empty(2)
    w = np.empty(2)
    u = np.empty(2)
    for c in range(2):
        for sgn in (1.0, -1.0):
            u[0], u[1] = b[0], b[1]
            u[c] += sgn * e
            held(p, v, u, dt, q, w)
            m = pieces(q, w, a, dt, buf)
            x, y = position(buf, m, t)
            if sgn > 0:
                J[0, c], J[1, c] = x, y
            else:
                J[0, c] = (J[0, c] - x) / (2 * e)
                J[1, c] = (J[1, c] - y) / (2 * e)
    return J


@njit(cache=True)
def step(p, v, goal, a, D, gain, dt, rows, counts, eps):
    n = p.shape[0]
    b = np.zeros((n, 2))
    pb = np.empty((n, 2))
    vb = np.empty((n, 2))
    for k in range(n):
        s = math.hypot(v[k, 0], v[k, 1])
        if s > 0:
            r = min(a, s / dt)
            b[k, 0], b[k, 1] = -r * v[k, 0] / s, -r * v[k, 1] / s
        held(p[k], v[k], b[k], dt, pb[k], vb[k])
    m = np.full(n, 4, dtype=np.int64)
    for i in range(n):
        rows[i, 0, 0], rows[i, 0, 1], rows[i, 0, 2] = 1.0, 0.0, a
        rows[i, 1, 0], rows[i, 1, 1], rows[i, 1, 2] = -1.0, 0.0, a
        rows[i, 2, 0], rows[i, 2, 1], rows[i, 2, 2] = 0.0, 1.0, a
        rows[i, 3, 0], rows[i, 3, 1], rows[i, 3, 2] = 0.0, -1.0, a
    ts = np.empty(24)
    hs = np.empty(24)
    bufa = np.empty((3, 8))
    bufb = np.empty((3, 8))
    buf = np.empty((3, 8))
    hmin = 1e300
    for i in range(n):
        for j in range(i + 1, n):
            h0, _ = pair_h(p[i], v[i], p[j], v[j], a, dt, D, ts, hs, bufa, bufb)
            hmin = min(hmin, h0)
            h1, nt = pair_h(pb[i], vb[i], pb[j], vb[j], a, dt, D, ts, hs, bufa, bufb)
            if h1 < h0 - 1e-12:
                counts[3] += 1  # the tail property failed
            ma = pieces(pb[i], vb[i], a, dt, bufa)
            mb = pieces(pb[j], vb[j], a, dt, bufb)
            for q in range(nt):
                if hs[q] > h1 + eps:
                    continue
                t = ts[q]
                xa, ya = position(bufa, ma, t)
                xb, yb = position(bufb, mb, t)
                dx, dy = xa - xb, ya - yb
                r = math.hypot(dx, dy)
                if r == 0.0:
                    continue
                nx, ny = dx / r, dy / r
                Ji = jac_u(p[i], v[i], b[i], dt, a, t, buf)
                Jj = jac_u(p[j], v[j], b[j], dt, a, t, buf)
                gix, giy = Ji[0, 0] * nx + Ji[1, 0] * ny, Ji[0, 1] * nx + Ji[1, 1] * ny
                gjx, gjy = -(Jj[0, 0] * nx + Jj[1, 0] * ny), -(Jj[0, 1] * nx + Jj[1, 1] * ny)
                rhs = min(0.0, -(hs[q] - (1.0 - gain * dt) * h0) / 2.0)
                for gx, gy, bb, k in ((gix, giy, b[i], i), (gjx, gjy, b[j], j)):
                    gn = math.hypot(gx, gy)
                    if gn < 1e-15:
                        continue
                    c = -(gx * bb[0] + gy * bb[1]) - rhs
                    mk = m[k]
                    if mk < rows.shape[1]:
                        rows[k, mk, 0], rows[k, mk, 1], rows[k, mk, 2] = -gx / gn, -gy / gn, c / gn
                        m[k] = mk + 1
                    else:
                        counts[2] += 1
    out = np.empty(2)
    u = np.empty((n, 2))
    active = 0
    for i in range(n):
        u0x = -(p[i, 0] - goal[i, 0]) - 1.5 * v[i, 0]
        u0y = -(p[i, 1] - goal[i, 1]) - 1.5 * v[i, 1]
        u0x = min(max(u0x, -a), a)
        u0y = min(max(u0y, -a), a)
        res = solve_qp(rows[i], m[i], u0x, u0y, out)
        if res == 2:
            counts[0] += 1
            u[i, 0], u[i, 1] = b[i, 0], b[i, 1]
        else:
            u[i, 0], u[i, 1] = out[0], out[1]
            active += res == 1
    counts[1] += active
    # the held step, and the least distance inside it (sampled)
    least = 1e300
    for i in range(n):
        for j in range(i + 1, n):
            for f in (0.25, 0.5, 0.75):
                tt = f * dt
                dx = (
                    (p[i, 0] - p[j, 0])
                    + (v[i, 0] - v[j, 0]) * tt
                    + 0.5 * (u[i, 0] - u[j, 0]) * tt * tt
                )
                dy = (
                    (p[i, 1] - p[j, 1])
                    + (v[i, 1] - v[j, 1]) * tt
                    + 0.5 * (u[i, 1] - u[j, 1]) * tt * tt
                )
                least = min(least, math.hypot(dx, dy))
    for i in range(n):
        held(p[i].copy(), v[i].copy(), u[i], dt, p[i], v[i])
    return hmin, least


@njit(cache=True)
def min_pair(p):
    n = p.shape[0]
    best = 1e300
    for i in range(n):
        for j in range(i + 1, n):
            best = min(best, math.hypot(p[i, 0] - p[j, 0], p[i, 1] - p[j, 1]))
    return best


def run(seed, D=0.4, a=1.0, gain=5.0, dt=0.01, duration=30.0, eps=0.02):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(8, 21))
    p = rng.uniform(0, 5, (n, 2))
    angle = rng.uniform(0, 2 * np.pi, n)
    v = 0.5 * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    side = math.ceil(math.sqrt(n))
    lattice = np.array([(x, y) for x in range(side) for y in range(side)], float)[:n] * 1.0
    goal = lattice[rng.permutation(n)] + 2.5 - 0.5 * (side - 1)
    rows = np.empty((n, 4 + 12 * n, 3))
    counts = np.zeros(4, dtype=np.int64)
    clear = None
    least_after = np.inf
    for k in range(round(duration / dt)):
        hmin, inside = step(p, v, goal, a, D, gain, dt, rows, counts, eps)
        if clear is None and hmin >= 0.0:
            clear = k * dt
        if clear is not None:
            least_after = min(least_after, min_pair(p), inside)
    reached = float(np.max(np.hypot(*(p - goal).T))) < 0.05
    return n, clear, least_after, counts, reached


if __name__ == "__main__":
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    first = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    started = time.time()
    viol = infeasible = reached = never = tail = 0
    worst = np.inf
    for seed in range(first, first + runs):
        n, clear, least, counts, ok = run(seed)
        infeasible += counts[0] > 0
        tail += counts[3] > 0
        reached += ok
        if clear is None:
            never += 1
            continue
        worst = min(worst, least)
        viol += least < 0.4 * (1 - 1e-6)
        if least < 0.4 * (1 - 1e-6):
            print("  violation", seed, n, least, counts)
    print(
        f"runs {runs} from {first}: infeasible-runs {infeasible}, tail-failures {tail}, "
        f"violations {viol}, least after clear {worst:.7f}, never clear {never}, "
        f"reached {reached}, {time.time() - started:.0f} s"
    )
