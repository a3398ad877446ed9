"""The EKF's prediction over a control period, compiled (``Ekf.predict_batch``).

The formulas of :meth:`~tensegrity_mj.estimation.ekf.Ekf.predict`, reading by reading, for the
nominal state (trapezoid readings, mid-step attitude, the quaternion of :mod:`..frames`), then
one covariance step over the whole period: Phi = I + F T + (F T)^2 / 2 with the period's mean
rate and specific force, the smallest change of Phi that carries the heading direction exactly
(the observability constraint of docs/estimation.md), and the second-order Q_d. Written as
loops for Numba: a mission predicts 250 times a simulated second, and in NumPy the small
arrays cost more in call overhead than in arithmetic (14 us of CPU a period compiled, against
98 us for one NumPy ``predict`` with the period's mean reading).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import jitcache  # noqa: F401 (the kernels' cache stamp, before any cached kernel)

N_ERROR = 15


@njit(cache=True)
def _rotvec_quat(rx, ry, rz, out):
    """Exp of a rotation vector into out (4,), as ``frames.quat_from_rotvec``."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-8:
        w, x, y, z = 1.0 - angle * angle / 8.0, 0.5 * rx, 0.5 * ry, 0.5 * rz
        n = math.sqrt(w * w + x * x + y * y + z * z)
        out[0], out[1], out[2], out[3] = w / n, x / n, y / n, z / n
        return
    s = math.sin(0.5 * angle) / angle
    out[0], out[1], out[2], out[3] = math.cos(0.5 * angle), s * rx, s * ry, s * rz


@njit(cache=True)
def _qmul(a, b, out):
    """Hamilton product a (x) b into out (out may not alias a or b)."""
    aw, ax, ay, az = a[0], a[1], a[2], a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    out[0] = aw * bw - ax * bx - ay * by - az * bz
    out[1] = aw * bx + ax * bw + ay * bz - az * by
    out[2] = aw * by - ax * bz + ay * bw + az * bx
    out[3] = aw * bz + ax * by - ay * bx + az * bw


@njit(cache=True)
def _qmat(q, r):
    """R (3, 3) of a unit quaternion into r, as ``frames.unit_quat_to_matrix``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def _heading(p, v, q, n):
    """The heading direction [e_z x p, e_z x v, R^T e_z, 0, 0] into n (15,)."""
    n[:] = 0.0
    n[0], n[1] = -p[1], p[0]
    n[3], n[4] = -v[1], v[0]
    w, x, y, z = q[0], q[1], q[2], q[3]
    n[6] = 2 * (x * z - w * y)
    n[7] = 2 * (y * z + w * x)
    n[8] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def predict_batch(
    state, q, P, last_gyro, last_accel, t0, times, gyros, accels, gravity, qc_base, ranges
):
    """Propagate in place over readings k = 0..K-1 (``times`` (K,), ``gyros``/``accels`` (K, 3)).

    Args:
        state: (12,) p, v, b_g, b_a (updated: p and v).
        q: (4,) attitude (updated).
        P: (15, 15) covariance (updated).
        last_gyro, last_accel: the reading at ``t0`` (the trapezoid's first end).
        t0: the state's time.
        gravity: (3,) gravity vector (world).
        qc_base: (15,) continuous process noise densities.
        ranges: (2,) accelerometer and gyro range (a reading at it is clipped).

    Returns:
        The new time (the last reading's).
    """
    p = state[0:3]
    v = state[3:6]
    bg = state[6:9]
    ba = state[9:12]
    n_before = np.empty(N_ERROR)
    _heading(p, v, q, n_before)
    r0 = np.empty((3, 3))
    _qmat(q, r0)
    dqh = np.empty(4)
    tmp = np.empty(4)
    qn = np.empty(4)
    rm = np.empty((3, 3))
    om_sum = np.zeros(3)
    f_sum = np.zeros(3)
    om = np.empty(3)
    f = np.empty(3)
    a = np.empty(3)
    clip_v = 0.0
    clip_th = 0.0
    t = t0
    pg0, pg1, pg2 = last_gyro[0], last_gyro[1], last_gyro[2]
    pa0, pa1, pa2 = last_accel[0], last_accel[1], last_accel[2]
    for k in range(times.shape[0]):
        dt = times[k] - t
        t = times[k]
        g0, g1, g2 = gyros[k, 0], gyros[k, 1], gyros[k, 2]
        a0, a1, a2 = accels[k, 0], accels[k, 1], accels[k, 2]
        if dt > 0.0:
            om[0] = 0.5 * (pg0 + g0) - bg[0]
            om[1] = 0.5 * (pg1 + g1) - bg[1]
            om[2] = 0.5 * (pg2 + g2) - bg[2]
            f[0] = 0.5 * (pa0 + a0) - ba[0]
            f[1] = 0.5 * (pa1 + a1) - ba[1]
            f[2] = 0.5 * (pa2 + a2) - ba[2]
            _rotvec_quat(0.5 * dt * om[0], 0.5 * dt * om[1], 0.5 * dt * om[2], dqh)
            _qmul(q, dqh, tmp)
            _qmat(tmp, rm)
            for i in range(3):
                a[i] = rm[i, 0] * f[0] + rm[i, 1] * f[1] + rm[i, 2] * f[2] + gravity[i]
            for i in range(3):
                p[i] = p[i] + v[i] * dt + 0.5 * dt * dt * a[i]
                v[i] = v[i] + a[i] * dt
            _qmul(dqh, dqh, tmp)
            _qmul(q, tmp, qn)
            nq = math.sqrt(qn[0] ** 2 + qn[1] ** 2 + qn[2] ** 2 + qn[3] ** 2)
            for i in range(4):
                q[i] = qn[i] / nq
            for i in range(3):
                om_sum[i] += om[i] * dt
                f_sum[i] += f[i] * dt
            if abs(a0) >= ranges[0] or abs(a1) >= ranges[0] or abs(a2) >= ranges[0]:
                clip_v += ranges[0] * ranges[0] * dt * dt
            if abs(g0) >= ranges[1] or abs(g1) >= ranges[1] or abs(g2) >= ranges[1]:
                clip_th += ranges[1] * ranges[1] * dt * dt
        pg0, pg1, pg2, pa0, pa1, pa2 = g0, g1, g2, a0, a1, a2
    total = t - t0
    if total <= 0.0:
        return t
    for i in range(3):
        om[i] = om_sum[i] / total
        f[i] = f_sum[i] / total
    # continuous error dynamics F (docs/estimation.md): dp' = dv, dv' = -R [f]x dth - R dba,
    # dth' = -[w]x dth - dbg
    fc = np.zeros((N_ERROR, N_ERROR))
    for i in range(3):
        fc[i, 3 + i] = 1.0
        fc[6 + i, 9 + i] = -1.0
    sf = np.array([[0.0, -f[2], f[1]], [f[2], 0.0, -f[0]], [-f[1], f[0], 0.0]])
    for i in range(3):
        for j in range(3):
            s = 0.0
            for m in range(3):
                s += r0[i, m] * sf[m, j]
            fc[3 + i, 6 + j] = -s
            fc[3 + i, 12 + j] = -r0[i, j]
    fc[6, 7], fc[6, 8] = om[2], -om[1]
    fc[7, 6], fc[7, 8] = -om[2], om[0]
    fc[8, 6], fc[8, 7] = om[1], -om[0]
    fdt = fc * total
    phi = np.eye(N_ERROR) + fdt + 0.5 * (fdt @ fdt)
    # the observability constraint: phi + (n_after - phi n_before) n_before^T / |n_before|^2
    n_after = np.empty(N_ERROR)
    _heading(p, v, q, n_after)
    d = n_after - phi @ n_before
    nn = n_before @ n_before
    for i in range(N_ERROR):
        for j in range(N_ERROR):
            phi[i, j] += d[i] * n_before[j] / nn
    qc = qc_base.copy()
    for i in range(3):
        qc[3 + i] += clip_v / total
        qc[6 + i] += clip_th / total
    fq = fc * qc  # F @ diag(qc): column j scaled by qc[j]
    qd = 0.5 * total * total * (fq + fq.T) + (total**3 / 3.0) * (fq @ fc.T)
    for i in range(N_ERROR):
        qd[i, i] += qc[i] * total
    pn = phi @ P @ phi.T + qd
    P[:, :] = 0.5 * (pn + pn.T)
    return t
