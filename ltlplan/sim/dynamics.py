"""The paper's unicycle with additive white noise, integrated by Euler-Maruyama: the numpy
API over the loop's compiled step (:mod:`ltlplan.sim.unicycle`), and the noise stream."""

from __future__ import annotations

import numpy as np

from ltlplan.sim import unicycle


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Return angles wrapped into (-pi, pi], the shape of ``theta``.

    >>> float(wrap_angle(np.array([np.pi]))[0]) == np.pi, float(wrap_angle(np.array([-np.pi]))[0])
    (True, 3.141592653589793)
    """
    flat = np.ascontiguousarray(theta, dtype=float).reshape(-1)
    out = np.empty_like(flat)
    unicycle.wrap_batch(flat, out)
    return out.reshape(np.shape(theta))


def unicycle_step(
    states: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float, noise: np.ndarray | None,
    sigma: np.ndarray | None = None,
) -> np.ndarray:
    """Return the states (B, 3) after one step of x' = v cos theta + w_x,
    y' = v sin theta + w_y, theta' = omega + w_theta.

    ``noise`` (B, 3) holds standard normal draws; each step adds sigma sqrt(dt) xi. The step
    is the compiled one the closed loop takes (:func:`ltlplan.sim.unicycle.em_step`).

    >>> unicycle_step(np.zeros((1, 3)), np.ones(1), np.zeros(1), 0.5, None).tolist()
    [[0.5, 0.0, 0.0]]
    """
    states = np.ascontiguousarray(states, dtype=float).reshape(-1, 3)
    count = len(states)
    noisy = noise is not None and sigma is not None
    out = np.empty_like(states)
    unicycle.unicycle_batch(
        states, np.ascontiguousarray(np.broadcast_to(v, count), dtype=float),
        np.ascontiguousarray(np.broadcast_to(omega, count), dtype=float), float(dt),
        np.ascontiguousarray(noise, dtype=float).reshape(count, 3) if noisy
        else np.zeros((count, 3)),
        np.ascontiguousarray(np.broadcast_to(sigma, 3), dtype=float) if noisy else np.zeros(3),
        noisy, out)
    return out


def unicycle3_step(
    states: np.ndarray, v: np.ndarray, omega: np.ndarray, v_z: np.ndarray, dt: float,
    noise: np.ndarray | None, sigma: np.ndarray | None = None, sigma_z: float = 0.0,
) -> np.ndarray:
    """Return the states (B, 4) = (x, y, theta, z) after one step of the unicycle with a
    vertical channel: (x, y, theta) as :func:`unicycle_step` (the same compiled step, from
    ``noise[:, :3]``), and z' = v_z + w_z, w_z of intensity ``sigma_z`` from ``noise[:, 3]``.

    The caller bounds v_z (``vehicle.v_z_max``): the step integrates what it is given.

    >>> unicycle3_step(np.zeros((1, 4)), np.ones(1), np.zeros(1), -np.ones(1), 0.5,
    ...                None).tolist()
    [[0.5, 0.0, 0.0, -0.5]]
    """
    states = np.ascontiguousarray(states, dtype=float).reshape(-1, 4)
    noisy = noise is not None and sigma is not None
    draws = np.asarray(noise, dtype=float).reshape(len(states), 4) if noisy else None
    out = np.empty_like(states)
    out[:, :3] = unicycle_step(states[:, :3], v, omega, dt,
                               None if draws is None else draws[:, :3], sigma)
    out[:, 3] = states[:, 3] + np.broadcast_to(np.asarray(v_z, dtype=float), len(states)) * dt
    if draws is not None:
        out[:, 3] += np.sqrt(dt) * draws[:, 3] * float(sigma_z)
    return out


class NoiseStream:
    """Standard normal draws for B rollouts, rollout k from its own generator seeded S + k.

    Draws come in blocks per generator, so a rollout's noise is the same whatever the batch
    it runs in. ``columns`` is 3 (w_x, w_y, w_theta) on 2-D sites and 4 (with w_z) on 3-D
    ones: a 2-D site's stream is today's, draw for draw.
    """

    def __init__(self, seed: int, count: int, block: int = 512, columns: int = 3) -> None:
        self._gens = [np.random.default_rng(seed + k) for k in range(count)]
        self._block = block
        self._columns = int(columns)

    @property
    def block(self) -> int:
        """The number of steps drawn at once per generator."""
        return self._block

    def draw_block(self, rows: np.ndarray) -> np.ndarray:
        """Return the next ``block`` steps of draws of the rollouts ``rows``: (len(rows),
        block, columns), advancing only their generators.

        The closed loop draws a block per rollout still running and skips the finished
        ones, whose draws no step uses.
        """
        out = np.empty((len(rows), self._block, self._columns))
        for i, k in enumerate(rows):
            self._gens[k].standard_normal(out=out[i])
        return out
