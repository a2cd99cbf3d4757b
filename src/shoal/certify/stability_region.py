"""Stability of A - lambda B2 K2 over a whole region of the plane, not at one lambda.

Where only a lower bound c on Re(lambda_2) is proven (:mod:`shoal.graph.spectral_bounds`), a
given K2 cannot be checked eigenvalue by eigenvalue. But every non-zero eigenvalue lies in
the region R = { Re(lambda) >= c } intersected with the Gershgorin disk
|lambda - d_max| <= d_max, which is convex. The subsystem's characteristic polynomial
s^2 + a1 s + a2, with a1 = -k12 + lambda k22 and a2 = -k11 + lambda k21 (Theorem 1), has
a root on the imaginary axis s = j w exactly when

    lambda = N(w) / D(w),  N = w^2 + k11 + j w k12,  D = k21 + j w k22.

Roots move continuously with lambda and change half-plane only on that curve, so when the
curve misses R and the subsystem is stable at one point of R, it is stable on all of R.
In u = w^2 >= 0 the two conditions for the curve to meet R are polynomial:
Re(lambda) >= c is p(u) = Re(N conj D) - c |D|^2 >= 0 (linear in u), and the disk is
q(u) = |N|^2 - 2 d_max Re(N conj D) <= 0 (quadratic, convex). q <= 0 on an interval, and
a linear p is largest at one of its ends: the test is exact, no sampling.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shoal.certify.theory import stability


def stable_over_region(
    K1: Sequence[float], K2: Sequence[float], lower: float, d_max: float
) -> bool:
    """Whether A - lambda B2 K2 is Hurwitz for every lambda in R (module docstring).

    Parameters
    ----------
    K1, K2 : two numbers each
        The gains (Theorem 1's k11, k12 and k21, k22).
    lower : float
        c > 0: every non-zero eigenvalue has ``Re(lambda) >= c``.
    d_max : float
        The largest weighted in-degree (the Gershgorin disk's centre and radius).

    Returns
    -------
    bool
        True when stability holds on the whole region; False when the region meets the
        stability boundary (the true eigenvalues may still avoid it) or is unstable.
    """
    k11, k12 = (float(k) for k in K1)
    k21, k22 = (float(k) for k in K2)
    if not stability(K1, K2, np.array([complex(lower)])).stable:
        return False
    # q(u) = u^2 + b u + e; p(u) = g u + h  (u = w^2)
    b = 2.0 * k11 + k12 * k12 - 2.0 * d_max * (k21 + k12 * k22)
    e = k11 * k11 - 2.0 * d_max * k11 * k21
    g = k21 + k12 * k22 - lower * k22 * k22
    h = k11 * k21 - lower * k21 * k21
    discriminant = b * b - 4.0 * e
    if discriminant < 0:
        return True  # q > 0 everywhere: the curve never enters the disk
    root = math.sqrt(discriminant)
    low, high = max((-b - root) / 2.0, 0.0), (-b + root) / 2.0
    if high < 0:
        return True
    # a margin of rounding: touching the boundary counts as meeting it
    slack = 1e-12 * (1.0 + abs(g) * high + abs(h))
    return max(g * low + h, g * high + h) < -slack
