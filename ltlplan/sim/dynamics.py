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

    ``noise`` (B, 3) holds standard normal draws; each step adds sigma sqrt(dt) xi.

    >>> unicycle_step(np.zeros((1, 3)), np.ones(1), np.zeros(1), 0.5, None).tolist()
    [[0.5, 0.0, 0.0]]
    """
    theta = states[:, 2]
    out = np.empty_like(states)
    out[:, 0] = states[:, 0] + v * np.cos(theta) * dt
    out[:, 1] = states[:, 1] + v * np.sin(theta) * dt
    out[:, 2] = theta + omega * dt
    if noise is not None and sigma is not None:
        out += np.sqrt(dt) * noise * sigma
    out[:, 2] = wrap_angle(out[:, 2])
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
