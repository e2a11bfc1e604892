"""The unicycle's Euler-Maruyama step and the angle wrap, compiled: the one implementation
that the rollout loop (:mod:`ltlplan.sim.rollout`) and the numpy API
(:mod:`ltlplan.sim.dynamics`) call."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ltlplan.geometry.compiled import HOT_OPTIONS, JIT_OPTIONS

TWO_PI = 2 * np.pi


@njit(**HOT_OPTIONS)
def wrap(theta):
    """theta wrapped into (-pi, pi]: mod(theta + pi, 2 pi) - pi, with -pi mapped to pi."""
    u = theta + np.pi
    if not 0.0 < u < TWO_PI:
        # (fmod of u in (0, 2 pi) is u itself, exactly: only the others need it)
        u = np.mod(u, TWO_PI)
    w = u - np.pi
    return np.pi if w == -np.pi else w


@njit(**HOT_OPTIONS)
def em_step(x, y, theta, c, s, v, omega, dt, sqdt, n0, n1, n2, s0, s1, s2, noisy):
    """One Euler-Maruyama step of x' = v cos theta + w_x, y' = v sin theta + w_y,
    theta' = omega + w_theta from (x, y, theta), (c, s) = (cos, sin) theta: each axis adds
    sqdt * n_i * s_i (n standard normal, s the noise intensity) when ``noisy``. Returns the
    new (x, y, theta), theta wrapped."""
    x1 = x + v * c * dt
    y1 = y + v * s * dt
    t1 = theta + omega * dt
    if noisy:
        x1 += sqdt * n0 * s0
        y1 += sqdt * n1 * s1
        t1 += sqdt * n2 * s2
    return x1, y1, wrap(t1)


@njit(**JIT_OPTIONS)
def wrap_batch(theta, out):
    """:func:`wrap` of every entry of the 1-D ``theta``, into ``out``."""
    for i in range(theta.shape[0]):
        out[i] = wrap(theta[i])


@njit(**JIT_OPTIONS)
def unicycle_batch(states, v, omega, dt, noise, sigma, noisy, out):
    """:func:`em_step` for a batch; ``noise`` (B, 3) standard normals, ``sigma`` (3,)."""
    sq = np.sqrt(dt)
    for i in range(states.shape[0]):
        th = states[i, 2]
        out[i, 0], out[i, 1], out[i, 2] = em_step(
            states[i, 0], states[i, 1], th, math.cos(th), math.sin(th), v[i], omega[i], dt, sq,
            noise[i, 0], noise[i, 1], noise[i, 2], sigma[0], sigma[1], sigma[2], noisy)
