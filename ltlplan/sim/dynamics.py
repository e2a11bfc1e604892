"""The paper's unicycle with additive white noise, integrated by Euler-Maruyama."""

from __future__ import annotations

import numpy as np


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Return angles wrapped into (-pi, pi].

    >>> float(wrap_angle(np.array([np.pi]))[0]) == np.pi, float(wrap_angle(np.array([-np.pi]))[0])
    (True, 3.141592653589793)
    """
    wrapped = np.mod(theta + np.pi, 2 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def unicycle_step(
    states: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float, noise: np.ndarray | None,
    sigma: np.ndarray | None = None,
) -> np.ndarray:
    """Return the states (B, 3) after one step of x' = v cos theta + w_x,
    y' = v sin theta + w_y, theta' = omega + w_theta.

    ``noise`` (B, 3) holds standard normal draws; each step adds sigma sqrt(dt) xi. The step
    is the compiled one the closed loop takes (:func:`ltlplan.control.kernels.unicycle_batch`).

    >>> unicycle_step(np.zeros((1, 3)), np.ones(1), np.zeros(1), 0.5, None).tolist()
    [[0.5, 0.0, 0.0]]
    """
    from ltlplan.control import kernels

    states = np.ascontiguousarray(states, dtype=float).reshape(-1, 3)
    count = len(states)
    noisy = noise is not None and sigma is not None
    out = np.empty_like(states)
    kernels.unicycle_batch(
        states, np.ascontiguousarray(np.broadcast_to(v, count), dtype=float),
        np.ascontiguousarray(np.broadcast_to(omega, count), dtype=float), float(dt),
        np.ascontiguousarray(noise, dtype=float).reshape(count, 3) if noisy
        else np.zeros((count, 3)),
        np.ascontiguousarray(np.broadcast_to(sigma, 3), dtype=float) if noisy else np.zeros(3),
        noisy, out)
    return out


class NoiseStream:
    """Standard normal draws for B rollouts, rollout k from its own generator seeded S + k.

    Draws come in blocks per generator, so a rollout's noise is the same whatever the batch
    it runs in.
    """

    def __init__(self, seed: int, count: int, block: int = 512) -> None:
        self._gens = [np.random.default_rng(seed + k) for k in range(count)]
        self._block = block
        self._buf = np.empty((0, count, 3))
        self._pos = 0

    @property
    def block(self) -> int:
        """The number of steps drawn at once per generator."""
        return self._block

    def draw_block(self, rows: np.ndarray) -> np.ndarray:
        """Return the next ``block`` steps of draws of the rollouts ``rows``: (len(rows),
        block, 3), advancing only their generators.

        This is an alternative to :meth:`next` (use one or the other on a stream): the
        closed loop draws a block per rollout still running and skips the finished ones,
        whose draws no step uses. Rollout k's draws are the same either way.
        """
        out = np.empty((len(rows), self._block, 3))
        for i, k in enumerate(rows):
            self._gens[k].standard_normal(out=out[i])
        return out

    def next(self) -> np.ndarray:
        """Return the next (B, 3) draws."""
        if self._pos >= len(self._buf):
            self._buf = np.stack(
                [g.standard_normal((self._block, 3)) for g in self._gens], axis=1
            )
            self._pos = 0
        out = self._buf[self._pos]
        self._pos += 1
        return out
