"""The control law, compiled (numba): the one implementation of the potential field (CPFF)
and of the path follower, the CBF-QP safety filter over their nominal inputs (its barrier
rows, the blend, the relaxed QP and the max-min-rate fallback), for the closed loop and its
numpy callers.

Everything here works on one state at a time in plain loops, solving its QPs with the fast
backend's item solvers (:mod:`ltlplan.control.qp_fast`); the batch entry points loop over
states. The rollout loop that calls the law step by step lives in :mod:`ltlplan.sim.rollout`.

The law can hand its QPs to an outside solver (a backend that is not compiled into the loop,
see :mod:`ltlplan.control.qp`) without a second implementation of the law: a law that needs
an answer it does not have writes a *request* (the QP's rows, into
:class:`~ltlplan.control.records.QPRequests`) and returns ``PENDING`` before changing any
state; the caller answers it into the item's *tape* and runs the law again, which redoes
its work, deterministically, up to the same question and takes the answer from the tape.

The law's numbers come as a :class:`~ltlplan.control.records.LawParams` record, the
obstacles as :class:`~ltlplan.geometry.compiled.ObstacleArrays`.
"""

from __future__ import annotations

import math

from numba import njit

from ltlplan.control.qp_fast import max_min_item, qp_item
from ltlplan.control.records import (
    BOX_ROWS,
    N_HARD,
    N_RELAXED,
    OK,
    PENDING,
    REQ_HARD,
    REQ_RELAXED,
    law_scratch,
)
from ltlplan.geometry.compiled import HOT_OPTIONS, JIT_OPTIONS, barriers_at

_OPTS = JIT_OPTIONS
_HOT = HOT_OPTIONS

#: Distances to a core below this count as this in the repulsive potential (no 1/0).
MIN_DISTANCE = 1e-9
#: Input magnitudes below this count as this when scaling into the box (no 0/0).
TINY = 1e-300


# ================================================================ the control law


@njit(**_HOT)
def _hard_rows(c, s, p, soft, nx, ny, hs, hh, qa, qb):
    """The nominal CBF-QP in mu: the input box through J^-1, then one row per obstacle.

    An obstacle's safety barrier and its hard one share the normal, so the row is the
    tighter of the two: alpha h_safe - rho (rho_hard for a barrier that is never relaxed)
    and alpha h_hard - rho_hard.
    """
    vmax, lw = p.v_max, p.look * p.omega_max
    qa[0, 0], qa[0, 1], qb[0] = c, s, vmax
    qa[1, 0], qa[1, 1], qb[1] = -c, -s, vmax
    qa[2, 0], qa[2, 1], qb[2] = -s, c, lw
    qa[3, 0], qa[3, 1], qb[3] = s, -c, lw
    for i in range(BOX_ROWS):
        qa[i, 2] = 0.0
    for j in range(hs.shape[0]):
        qa[BOX_ROWS + j, 0], qa[BOX_ROWS + j, 1], qa[BOX_ROWS + j, 2] = -nx[j], -ny[j], 0.0
        safe = p.alpha * hs[j] - (p.rho if soft[j] else p.rho_hard)
        qb[BOX_ROWS + j] = min(safe, p.alpha * hh[j] - p.rho_hard)
    return BOX_ROWS + hs.shape[0]


@njit(**_HOT)
def _relaxed_rows(c, s, p, soft, nx, ny, hs, hh, qa, qb):
    """The relaxed QP in (mu, eps): box, hard radii, safety radii with slack, eps >= 0."""
    _hard_rows(c, s, p, soft, nx, ny, hs, hh, qa, qb)
    K = hs.shape[0]
    for j in range(K):
        qb[BOX_ROWS + j] = p.alpha * hh[j] - p.rho_hard
    row = BOX_ROWS + K
    for j in range(K):
        if soft[j]:
            qa[row, 0], qa[row, 1], qa[row, 2] = -nx[j], -ny[j], -1.0
            qb[row] = p.alpha * hs[j] - p.rho
            row += 1
    qa[row, 0], qa[row, 1], qa[row, 2], qb[row] = 0.0, 0.0, -1.0, 0.0
    return row + 1


@njit(**_HOT)
def _solve_or_ask(k, kind, c, s, mx, my, p, obst, sc, req):
    """Solve QP ``kind`` (REQ_HARD: :func:`_hard_rows`, REQ_RELAXED: :func:`_relaxed_rows`)
    of item ``k`` at heading (c, s) and nominal mu = (mx, my) in place, or take / request
    its answer (``p.external``).

    Returns (status, feasible, x0, x1): status PENDING when a request was written.
    """
    x0v, wv, qa, qb = sc.x0, sc.w, sc.qa, sc.qb
    x0v[0], x0v[1], x0v[2] = mx, my, 0.0
    if kind == REQ_HARD:
        n = N_HARD
        m = _hard_rows(c, s, p, obst.soft, sc.nx, sc.ny, sc.hs, sc.hh, qa, qb)
        wv[0], wv[1], wv[2] = 1.0, 1.0, 1.0
    else:
        n = N_RELAXED
        m = _relaxed_rows(c, s, p, obst.soft, sc.nx, sc.ny, sc.hs, sc.hh, qa, qb)
        wv[0], wv[1], wv[2] = p.k1, p.k1, p.k2
    slot = kind - 1
    if p.external:
        known = req.tape_ok[k, slot]
        if known < 0:
            req.kind[k] = kind
            req.m[k] = m
            for i in range(m):
                req.A[k, i, 0], req.A[k, i, 1], req.A[k, i, 2] = qa[i, 0], qa[i, 1], qa[i, 2]
                req.b[k, i] = qb[i]
            req.x0[k, 0], req.x0[k, 1], req.x0[k, 2] = mx, my, 0.0
            return PENDING, False, 0.0, 0.0
        return OK, known == 1, req.tape_x[k, slot, 0], req.tape_x[k, slot, 1]
    ok = qp_item(n, m, x0v, qa, qb, wv, p.qp_tol, sc.An, sc.bn, sc.bsc, sc.obj1, sc.obj2,
                 sc.xout)
    return OK, ok, sc.xout[0], sc.xout[1]


@njit(inline="always", **_HOT)
def cpff(c, s, qx, qy, tx, ty, px, py, p, obst, sc):
    """The potential-field point velocity (mu_x, mu_y) toward target t, plus the
    perturbation p, scaled into the input box: attraction, and repulsion within
    ``influence`` of each safety radius (barriers ``sc.dist``, ``nx``, ``ny`` at q)."""
    dist, nx, ny = sc.dist, sc.nx, sc.ny
    K = obst.safety.shape[0]
    mx = -p.k_attr * (qx - tx)
    my = -p.k_attr * (qy - ty)
    if K:
        gx = gy = 0.0
        for j in range(K):
            d = max(dist[j], MIN_DISTANCE)
            d_infl = obst.safety[j] + p.influence
            gain = p.eta * (1.0 / d - 1.0 / d_infl) / (d * d) if d <= d_infl else 0.0
            gx += gain * nx[j]
            gy += gain * ny[j]
        mx, my = mx + gx, my + gy
    mx, my = mx + px, my + py
    # scale the point velocity so that its (v, omega) fits the input bounds
    v = c * mx + s * my
    w = (-s * mx + c * my) / p.look
    scale = min(min(1.0, p.v_max / max(abs(v), TINY)), p.omega_max / max(abs(w), TINY))
    return mx * scale, my * scale


@njit(inline="always", **_HOT)
def _blend(hs, K, p):
    """The share lambda of the filtered input: 1 when the nearest safety barrier is within
    the activation distance a, else 0; with ``p.smooth`` a ramp from 1 at a to 0 at 2 a."""
    h_min = hs[0]
    for j in range(1, K):
        h_min = min(h_min, hs[j])
    a = p.activation
    if p.smooth:
        return min(max((2.0 * a - h_min) / a, 0.0), 1.0)
    return 1.0 if h_min < a else 0.0


@njit(**_HOT)
def _fallback(c, s, K, p, nx, ny, hh, rate, crate):
    """The input in the box maximising the least hard-barrier margin, as mu."""
    look = p.look
    for j in range(K):
        rate[j, 0] = nx[j] * c + ny[j] * s
        rate[j, 1] = look * (-nx[j] * s + ny[j] * c)
        crate[j] = p.alpha * hh[j]
    u0, u1 = max_min_item(K, rate, crate, -p.v_max, -p.omega_max, p.v_max, p.omega_max)
    return c * u0 - look * s * u1, s * u0 + look * c * u1


@njit(inline="always", **_HOT)
def _filtered(k, c, s, mx, my, K, p, obst, sc, req):
    """The CBF-QP's answer for the nominal mu = (mx, my): the hard QP, else the relaxed one,
    else the max-min-rate input. Returns (status, mu_x, mu_y, relaxed, fallback); status
    PENDING when a request was written."""
    st, ok, zx, zy = _solve_or_ask(k, REQ_HARD, c, s, mx, my, p, obst, sc, req)
    if st == PENDING or ok:
        return st, zx, zy, False, False
    st, ok, zx, zy = _solve_or_ask(k, REQ_RELAXED, c, s, mx, my, p, obst, sc, req)
    if st == PENDING or ok:
        return st, zx, zy, ok, True
    zx, zy = _fallback(c, s, K, p, sc.nx, sc.ny, sc.hh, sc.rate, sc.crate)
    return OK, zx, zy, False, True


@njit(inline="always", **_HOT)
def safety_filter(k, c, s, mx, my, p, obst, sc, req):
    """The inputs of item ``k`` at heading (cos, sin) = (c, s) from the nominal point
    velocity (mx, my), given the barriers (``sc.dist``, ``nx``, ``ny``, ``hs``, ``hh``) at q.

    Below the activation distance the CBF-QP (hard, on the barriers as given) blended by
    lambda; a QP infeasible falls back to the relaxed one (slack on the safety barriers),
    then to the max-min-rate input. Writes ``sc.out`` = (v, omega, lambda, relaxed,
    fallback) and returns OK, or PENDING after writing a request (``p.external`` and no
    answer taped).
    """
    K = obst.safety.shape[0]
    lam = 0.0
    relaxed = fallback = False
    ux, uy = mx, my
    if K:
        lam = _blend(sc.hs, K, p)
        if lam > 0.0:
            st, zx, zy, relaxed, fallback = _filtered(k, c, s, mx, my, K, p, obst, sc, req)
            if st == PENDING:
                return PENDING
            ux = lam * zx + (1.0 - lam) * mx
            uy = lam * zy + (1.0 - lam) * my
    v = c * ux + s * uy
    w = (-s * ux + c * uy) / p.look
    out = sc.out
    out[0] = min(max(v, -p.v_max), p.v_max)
    out[1] = min(max(w, -p.omega_max), p.omega_max)
    out[2] = lam
    out[3] = 1.0 if relaxed else 0.0
    out[4] = 1.0 if fallback else 0.0
    return OK


@njit(inline="always", **_HOT)
def law(k, c, s, qx, qy, tx, ty, px, py, p, obst, sc, req):
    """The potential-field law of item ``k``: :func:`cpff` toward target t (look-ahead point
    q, perturbation p) through :func:`safety_filter`; OK or PENDING, ``sc.out`` written."""
    mx, my = cpff(c, s, qx, qy, tx, ty, px, py, p, obst, sc)
    return safety_filter(k, c, s, mx, my, p, obst, sc, req)


# ================================================================ the path follower

#: A carrot closer than this to the body gives no direction: the follower stops turning.
MIN_CARROT = 1e-6
#: Past a stop, the follower turns in place until its heading is this close to the
#: carrot's bearing (cosine of 10 degrees).
ALIGN_COS = math.cos(math.radians(10.0))


@njit(**_HOT)
def path_locate(px, py, xy, sa, seg, s0, reach):
    """Return (segment, arc length, signed distance) of the point of the path nearest to p
    among those with arc length in [s0, s0 + reach], searched from segment ``seg`` on (the
    first nearest on ties). The distance is positive left of the path's direction."""
    n = sa.shape[0]
    smax = s0 + reach
    best = math.inf
    bseg, bs, be = seg, s0, 0.0
    j = seg
    while j < n - 1 and sa[j] <= smax:
        ax, ay = xy[j, 0], xy[j, 1]
        ln = sa[j + 1] - sa[j]
        if ln > 0.0:
            ux, uy = (xy[j + 1, 0] - ax) / ln, (xy[j + 1, 1] - ay) / ln
            t = (px - ax) * ux + (py - ay) * uy
            t = min(max(t, max(s0 - sa[j], 0.0)), min(smax - sa[j], ln))
            fx, fy = ax + t * ux, ay + t * uy
            d = math.hypot(px - fx, py - fy)
            if d < best:
                side = ux * (py - ay) - uy * (px - ax)
                best, bseg, bs = d, j, sa[j] + t
                be = -d if side < 0.0 else d
        j += 1
    return bseg, bs, be


@njit(**_HOT)
def path_point(xy, sa, seg, s):
    """Return the point of the path at arc length ``s`` (clamped to the path), searched from
    segment ``seg`` on."""
    n = sa.shape[0]
    j = seg
    while j < n - 2 and sa[j + 1] < s:
        j += 1
    ln = sa[j + 1] - sa[j]
    t = min(max((s - sa[j]) / ln, 0.0), 1.0) if ln > 0.0 else 0.0
    return xy[j, 0] + t * (xy[j + 1, 0] - xy[j, 0]), xy[j, 1] + t * (xy[j + 1, 1] - xy[j, 1])


@njit(**_HOT)
def profile_at(prof, step, s):
    """The speed profile at arc length ``s`` (linear between samples, clamped)."""
    u = max(s, 0.0) / step
    i = int(u)
    if i >= prof.shape[0] - 1:
        return prof[prof.shape[0] - 1]
    f = u - i
    return prof[i] * (1.0 - f) + prof[i + 1] * f


@njit(**_HOT)
def follow(X, Y, c, s, sp, seg, stop_s, passed_s, v_prev, stop, path, p, dt):
    """The follower's nominal (v, omega) for the body at (X, Y), heading (c, s), whose
    projection on the path is at arc length ``sp`` (segment ``seg``), with ``v_prev`` the
    speed applied last step; ``passed_s`` is the arc length of the last corner passed that
    was too sharp to cut (its slow-down is over once passed), or 0.

    Pure pursuit of the carrot, the path point ``p.carrot`` ahead (never past the next
    corner too sharp to cut, ``stop_s``): curvature 2 sin(a) / |carrot - body| at the
    profile's speed, slowed by cos(a) (a the heading error) and so that the curvature takes
    at most ``turn_share`` of omega_max; a carrot sideways or behind adds a turn toward it
    (in place when behind, or when more than 10 degrees off within a carrot past a stop).
    ``stop`` asks to stop. The speed never reverses and changes by
    at most a_max dt from ``v_prev``.
    """
    v_des = 0.0
    kappa = 0.0
    turn = 0.0
    if not stop:
        cx, cy = path_point(path.xy, path.s, seg, min(sp + p.carrot, stop_s))
        dx, dy = cx - X, cy - Y
        ld = math.hypot(dx, dy)
        if ld > MIN_CARROT:
            sa = (c * dy - s * dx) / ld
            ca = (c * dx + s * dy) / ld
            kappa = 2.0 * sa / ld
            # within a carrot past a stop, turn in place until facing the carrot: pure
            # pursuit from across the path would swing out by up to half the carrot
            ahead = 0.0 if 0.0 < passed_s and sp < passed_s + p.carrot and ca < ALIGN_COS \
                else max(ca, 0.0)
            v_des = profile_at(path.prof, path.step, max(sp, passed_s)) * ahead
            cap = p.turn_share * p.omega_max
            if v_des * abs(kappa) > cap:
                v_des = cap / abs(kappa)
            turn = (1.0 - ahead) * p.k_turn * math.atan2(sa, ca)
    dv = p.a_max * dt
    v = min(max(v_des, v_prev - dv), v_prev + dv)
    v = min(max(v, -p.v_max), p.v_max)
    w = v * kappa + turn
    return v, min(max(w, -p.omega_max), p.omega_max)


@njit(**_OPTS)
def _law_or_filter(states, given, perturb, filtered, p, obst, req, out, status):
    """The batch kernel of :func:`law_batch` (``filtered`` False: ``given`` the targets) and
    :func:`filter_batch` (True: ``given`` the nominal (v, omega), ``perturb`` unused)."""
    K = obst.safety.shape[0]
    sc = law_scratch(K, req.A.shape[1])
    look = p.look
    for i in range(states.shape[0]):
        if status[i] == OK:
            continue
        th = states[i, 2]
        c, s = math.cos(th), math.sin(th)
        qx, qy = states[i, 0] + look * c, states[i, 1] + look * s
        if K:
            barriers_at(qx, qy, obst, look, sc.dist, sc.nx, sc.ny, sc.hs, sc.hh)
        if filtered:
            v, w = given[i, 0], given[i, 1]
            mx, my = c * v - look * s * w, s * v + look * c * w
        else:
            mx, my = cpff(c, s, qx, qy, given[i, 0], given[i, 1], perturb[i, 0], perturb[i, 1],
                          p, obst, sc)
        status[i] = safety_filter(i, c, s, mx, my, p, obst, sc, req)
        for j in range(5):
            out[i, j] = sc.out[j]


@njit(**_OPTS)
def law_batch(states, targets, perturb, p, obst, req, out, status):
    """:func:`law` for a batch of states (B, 3), targets (B, 2), perturbations (B, 2).

    Writes ``out`` (B, 5); items whose status is already OK (from an earlier pass) are
    skipped.
    """
    _law_or_filter(states, targets, perturb, False, p, obst, req, out, status)


@njit(**_OPTS)
def filter_batch(states, nominal, p, obst, req, out, status):
    """:func:`safety_filter` for a batch of states (B, 3) and nominal inputs (B, 2) = (v,
    omega); writes ``out`` (B, 5), skipping items whose status is already OK."""
    _law_or_filter(states, nominal, nominal, True, p, obst, req, out, status)
