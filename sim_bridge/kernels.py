"""The plants' stepping kernels: RK4 of ``paper_plant.py``'s and ``f450_plant.py``'s models, in Numba's subset.

They run 1,000 times per simulated second: compiled, a step costs about 1.4 us (paper) and 1.7 us (F450)
against 20-29 us in pure Python, which is what makes the offline runner, lockstep SITL and campaigns fast.
The plants do not import this module themselves but take its two entry points, ``paper_advance`` and
``f450_advance``, from ``compiled.py``: compiled ahead of time when ``make`` could build them, so that a
process need not import Numba at all, and jitted by Numba from here otherwise. Only the simulator needs
them; the onboard node never imports this module.

Constants reach a kernel as arguments (``THRUST_TOL_N`` as ``slack``): Numba's cache would keep an
imported constant's value from when it compiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# --- paper Eq. 20 (paper_plant.py) ----------------------------------------------------------------

@njit(cache=True)
def _forcing(t: float, u: np.ndarray, origin: float, dist: np.ndarray, faults: np.ndarray,
             applied: np.ndarray, accel: np.ndarray) -> None:
    """Fill ``applied`` (U after Eq. 19 faults) and ``accel`` (the d_i) at plant time ``t``."""
    applied[:] = u
    accel[:] = 0.0
    if math.isnan(origin):
        return
    ts = t - origin
    for row in dist:
        if row[0] <= ts < row[1]:
            value = row[2] + row[3] * math.sin(row[4] * ts + row[5])
            for i in range(6):
                accel[i] += row[6 + i] * value
    for row in faults:
        if row[0] <= ts < row[1]:
            bias = row[3] + row[4] * math.sin(row[5] * ts + row[6])
            for i in range(4):
                if row[7 + i] != 0.0:
                    applied[i] = row[2] * applied[i] + bias


@njit(cache=True)
def _derivative(s: np.ndarray, applied: np.ndarray, accel: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:
    """Paper Eq. 20. ``p`` = m, Ixx, Iyy, Izz, kx, ky, kz, k1, k2, k3, g."""
    m, ixx, iyy, izz = p[0], p[1], p[2], p[3]
    cph, sph = math.cos(s[6]), math.sin(s[6])
    cth, sth = math.cos(s[7]), math.sin(s[7])
    cps, sps = math.cos(s[8]), math.sin(s[8])
    a = applied[0] / m
    out[0], out[1], out[2] = s[3], s[4], s[5]
    out[3] = (cph * sth * cps + sph * sps) * a - p[4] / m * s[3] + accel[0]
    out[4] = (cph * sth * sps - sph * cps) * a - p[5] / m * s[4] + accel[1]
    out[5] = cph * cth * a - p[10] - p[6] / m * s[5] + accel[2]
    out[6], out[7], out[8] = s[9], s[10], s[11]
    out[9] = (iyy - izz) / ixx * s[10] * s[11] + applied[1] / ixx - p[7] / ixx * s[9] + accel[3]
    out[10] = (izz - ixx) / iyy * s[9] * s[11] + applied[2] / iyy - p[8] / iyy * s[10] + accel[4]
    out[11] = (ixx - iyy) / izz * s[9] * s[10] + applied[3] / izz - p[9] / izz * s[11] + accel[5]


@njit(cache=True)
def paper_advance(s: np.ndarray, first_step: int, h: float, steps: int, u: np.ndarray, p: np.ndarray, origin: float,
             dist: np.ndarray, faults: np.ndarray, applied_out: np.ndarray, accel_out: np.ndarray,
             lumped_max: np.ndarray) -> None:
    """RK4 for ``steps`` steps in place on ``s``; leaves the last step's inputs and d_i in the outputs
    and raises ``lumped_max`` to the paper's lumped d-bar per axis, checked every step (``_lumped``)."""
    k1, k2, k3, k4 = np.empty(12), np.empty(12), np.empty(12), np.empty(12)
    tmp = np.empty(12)
    applied, accel = np.empty(4), np.empty(6)
    for n in range(steps):
        t = (first_step + n) * h
        _forcing(t, u, origin, dist, faults, applied, accel)
        _derivative(s, applied, accel, p, k1)
        _forcing(t + 0.5 * h, u, origin, dist, faults, applied, accel)
        tmp[:] = s + 0.5 * h * k1
        _derivative(tmp, applied, accel, p, k2)
        tmp[:] = s + 0.5 * h * k2
        _derivative(tmp, applied, accel, p, k3)
        _forcing(t + h, u, origin, dist, faults, applied, accel)
        tmp[:] = s + h * k3
        _derivative(tmp, applied, accel, p, k4)
        s += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        _forcing(t, u, origin, dist, faults, applied_out, accel_out)
        _lumped(s, u, applied_out, accel_out, p, lumped_max)


@njit(cache=True)
def _lumped(s: np.ndarray, u: np.ndarray, applied: np.ndarray, accel: np.ndarray, p: np.ndarray,
            lumped_max: np.ndarray) -> None:
    """The paper's lumped d-bar per axis: what acts beyond the nominal model for the commanded U."""
    cph, sph = math.cos(s[6]), math.sin(s[6])
    cth, sth = math.cos(s[7]), math.sin(s[7])
    cps, sps = math.cos(s[8]), math.sin(s[8])
    thrust = (applied[0] - u[0]) / p[0]
    lumped = np.empty(6)
    lumped[0] = (cph * sth * cps + sph * sps) * thrust + accel[0]
    lumped[1] = (cph * sth * sps - sph * cps) * thrust + accel[1]
    lumped[2] = cph * cth * thrust + accel[2]
    for i in range(3):
        lumped[3 + i] = (applied[1 + i] - u[1 + i]) / p[1 + i] + accel[3 + i]
    for i in range(6):
        lumped_max[i] = max(lumped_max[i], abs(lumped[i]))


# --- the F450 (f450_plant.py) ---------------------------------------------------------------------

@njit(cache=True)
def _effects_at(rows: np.ndarray, ts: float, b: float, lag: float, out: np.ndarray) -> None:
    """``perturbations.motor_effects`` compiled: per motor ``(b scale, thrust offset, speed gain, lag)`` at scenario
    time ``ts`` (NaN: before the origin, all healthy)."""
    for i in range(4):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = 1.0, 0.0, 1.0, 1.0
    if not math.isnan(ts):
        for row in rows:
            if not (ts >= row[0] and ts < row[1]):
                continue
            i = int(row[2]) - 1
            kind = row[3]
            if kind == 0.0:
                out[i, 0] *= row[4]
            elif kind == 1.0:
                out[i, 1] += row[5]
            elif kind == 2.0:
                out[i, 3] = 0.0
            else:
                out[i, 0], out[i, 1], out[i, 2] = 0.0, 0.0, 0.0
    for i in range(4):
        out[i, 0] = out[i, 0] * b
        out[i, 3] = lag if out[i, 3] != 0.0 else 0.0


@njit(cache=True)
def _yaw_share(share: float, d: np.ndarray, e: np.ndarray, lo: float, hi: float, slack: float) -> float:
    """``Mixer._yaw_share`` compiled; NaN for None. ``slack`` is ``THRUST_TOL_N``, passed in: numba's cache
    would keep an imported constant's value from when it compiled."""
    lo, hi = lo - slack, hi + slack
    a_lo, a_hi = 0.0, 1.0
    for i in range(4):
        f = share + d[i]
        ei = e[i]
        if ei > 0.0:
            a_lo, a_hi = max(a_lo, (lo - f) / ei), min(a_hi, (hi - f) / ei)
        elif ei < 0.0:
            a_lo, a_hi = max(a_lo, (hi - f) / ei), min(a_hi, (lo - f) / ei)
        elif not (lo <= f <= hi):
            return math.nan
    return a_hi if a_lo <= a_hi else math.nan


@njit(cache=True)
def _speed_commands(u: np.ndarray, inv: np.ndarray, lo: float, hi: float, ib: float, slack: float,
                    out: np.ndarray) -> None:
    """``Mixer.allocate`` then ``sqrt(F / b)`` per rotor, compiled (the same operations in the same order)."""
    roll, pitch, yaw = u[1], u[2], u[3]
    d = np.empty(4)
    e = np.empty(4)
    for i in range(4):
        d[i] = inv[i, 1] * roll + inv[i, 2] * pitch
        e[i] = inv[i, 3] * yaw
    share = inv[0, 0] * u[0]
    alpha = _yaw_share(share, d, e, lo, hi, slack)
    if math.isnan(alpha):
        low, high = d.min(), d.max()
        if high - low > hi - lo:
            scale = (hi - lo) / (high - low)
            for i in range(4):
                d[i] = d[i] * scale
            share = lo - low * scale
        else:
            share = min(max(share, lo - low), hi - high)
        alpha = _yaw_share(share, d, e, lo, hi, slack)
        if math.isnan(alpha):
            alpha = 0.0
    for i in range(4):
        f = min(max(share + d[i] + alpha * e[i], lo), hi)
        out[i] = math.sqrt(f * ib) if f > 0.0 else 0.0


@njit(cache=True)
def _deriv(c: np.ndarray, dacc: np.ndarray, fx: np.ndarray, k: np.ndarray, wind: tuple[float, float, float],
           vx: float, vy: float, vz: float, qw: float, qx: float, qy: float, qz: float, p_: float, q: float,
           r: float, w1: float, w2: float, w3: float, w4: float, out: np.ndarray) -> None:
    """The 14 derivatives (velocity, quaternion, body rates, rotor speeds) of ``F450Plant``'s model.

    ``c`` rotor speed commands, ``dacc`` the scenario's d_i, ``fx`` per-motor fault effects, ``k`` the
    constants of ``F450Plant._constants``."""
    im, iix, iiy, iiz, jx, jy, jz, cx, cy, cz, kq, k1, k2, k3, g = k[0:15]
    f1 = fx[0, 0] * w1 * w1 + fx[0, 1]
    f2 = fx[1, 0] * w2 * w2 + fx[1, 1]
    f3 = fx[2, 0] * w3 * w3 + fx[2, 1]
    f4 = fx[3, 0] * w4 * w4 + fx[3, 1]
    if f1 < 0.0:
        f1 = 0.0
    if f2 < 0.0:
        f2 = 0.0
    if f3 < 0.0:
        f3 = 0.0
    if f4 < 0.0:
        f4 = 0.0
    a = (f1 + f2 + f3 + f4) * im
    ux, uy, uz = vx - wind[0], vy - wind[1], vz - wind[2]
    quad = kq * math.sqrt(ux * ux + uy * uy + uz * uz) * im
    out[0] = 2.0 * (qx * qz + qw * qy) * a - (cx + quad) * ux + dacc[0]
    out[1] = 2.0 * (qy * qz - qw * qx) * a - (cy + quad) * uy + dacc[1]
    out[2] = (qw * qw - qx * qx - qy * qy + qz * qz) * a - (cz + quad) * uz - g + dacc[2]
    out[3] = -0.5 * (qx * p_ + qy * q + qz * r)
    out[4] = 0.5 * (qw * p_ + qy * r - qz * q)
    out[5] = 0.5 * (qw * q + qz * p_ - qx * r)
    out[6] = 0.5 * (qw * r + qx * q - qy * p_)
    out[7] = (jx * q * r + k[15] * f1 + k[16] * f2 + k[17] * f3 + k[18] * f4 - k1 * p_) * iix + dacc[3]
    out[8] = (jy * p_ * r + k[19] * f1 + k[20] * f2 + k[21] * f3 + k[22] * f4 - k2 * q) * iiy + dacc[4]
    out[9] = (jz * p_ * q + k[23] * f1 + k[24] * f2 + k[25] * f3 + k[26] * f4 - k3 * r) * iiz + dacc[5]
    out[10] = fx[0, 3] * (fx[0, 2] * c[0] - w1)
    out[11] = fx[1, 3] * (fx[1, 2] * c[1] - w2)
    out[12] = fx[2, 3] * (fx[2, 2] * c[2] - w3)
    out[13] = fx[3, 3] * (fx[3, 2] * c[3] - w4)


@njit(cache=True)
def _stage_forcing(t: float, u: np.ndarray, origin: float, dist: np.ndarray, faults: np.ndarray,
                   inv: np.ndarray, mix: np.ndarray, speeds: np.ndarray, accel: np.ndarray) -> None:
    """Rotor speed commands for the faulted ``U`` (paper Eq. 19) and the d_i at plant time ``t``."""
    applied = np.empty(4)
    _forcing(t, u, origin, dist, faults, applied, accel)
    _speed_commands(applied, inv, mix[0], mix[1], mix[2], mix[4], speeds)


@njit(cache=True)
def f450_advance(s: np.ndarray, n0: int, h: float, steps: int, u: np.ndarray, k: np.ndarray, inv: np.ndarray,
             mix: np.ndarray, origin: float, dist: np.ndarray, faults: np.ndarray, motor_rows: np.ndarray,
             winds: np.ndarray, effects: np.ndarray, lumped_max: np.ndarray) -> None:
    """RK4 for ``steps`` steps in place on ``s`` (17 states), as ``tests/f450_reference.py`` steps them.

    ``winds`` holds each step's wind (zero rows when calm); ``effects`` carries the motor fault effects
    in and out; ``lumped_max`` the largest lumped disturbance per axis."""
    b, lag = mix[3], k[15 + 12]
    h2 = 0.5 * h
    h6 = h / 6.0
    im, iix, iiy, iiz, jx, jy, jz, cx, cy, cz = k[0:10]
    g = k[14]
    ua, up, uq, ur = u[0] * im, u[1] * iix, u[2] * iiy, u[3] * iiz
    gx, gy, gz = jx * iix, jy * iiy, jz * iiz
    rx, ry, rz = k[11] * iix, k[12] * iiy, k[13] * iiz
    ca, cb, cc = np.empty(4), np.empty(4), np.empty(4)
    da, db, dc = np.empty(6), np.empty(6), np.empty(6)
    k1, k2, k3, k4 = np.empty(14), np.empty(14), np.empty(14), np.empty(14)
    constant = dist.shape[0] == 0 and faults.shape[0] == 0
    if constant:
        _stage_forcing(n0 * h, u, origin, dist, faults, inv, mix, ca, da)
        cb[:], cc[:], db[:], dc[:] = ca, ca, da, da
    x, y, z, vx, vy, vz, qw, qx, qy, qz, p_, q, r, w1, w2, w3, w4 = s
    for i in range(steps):
        t = (n0 + i) * h
        ts = t - origin  # NaN before the origin
        wind = (winds[i, 0], winds[i, 1], winds[i, 2])
        if motor_rows.shape[0]:
            _effects_at(motor_rows, ts, b, lag, effects)
        if not constant:  # the end of one step is the start of the next
            if i:
                ca[:], da[:] = cc, dc
            else:
                _stage_forcing(t, u, origin, dist, faults, inv, mix, ca, da)
            _stage_forcing(t + h2, u, origin, dist, faults, inv, mix, cb, db)
            _stage_forcing(t + h, u, origin, dist, faults, inv, mix, cc, dc)
        _deriv(ca, da, effects, k, wind, vx, vy, vz, qw, qx, qy, qz, p_, q, r, w1, w2, w3, w4, k1)
        v2x, v2y, v2z = vx + h2 * k1[0], vy + h2 * k1[1], vz + h2 * k1[2]
        _deriv(cb, db, effects, k, wind, v2x, v2y, v2z, qw + h2 * k1[3], qx + h2 * k1[4], qy + h2 * k1[5],
               qz + h2 * k1[6], p_ + h2 * k1[7], q + h2 * k1[8], r + h2 * k1[9],
               w1 + h2 * k1[10], w2 + h2 * k1[11], w3 + h2 * k1[12], w4 + h2 * k1[13], k2)
        v3x, v3y, v3z = vx + h2 * k2[0], vy + h2 * k2[1], vz + h2 * k2[2]
        _deriv(cb, db, effects, k, wind, v3x, v3y, v3z, qw + h2 * k2[3], qx + h2 * k2[4], qy + h2 * k2[5],
               qz + h2 * k2[6], p_ + h2 * k2[7], q + h2 * k2[8], r + h2 * k2[9],
               w1 + h2 * k2[10], w2 + h2 * k2[11], w3 + h2 * k2[12], w4 + h2 * k2[13], k3)
        v4x, v4y, v4z = vx + h * k3[0], vy + h * k3[1], vz + h * k3[2]
        _deriv(cc, dc, effects, k, wind, v4x, v4y, v4z, qw + h * k3[3], qx + h * k3[4], qy + h * k3[5],
               qz + h * k3[6], p_ + h * k3[7], q + h * k3[8], r + h * k3[9],
               w1 + h * k3[10], w2 + h * k3[11], w3 + h * k3[12], w4 + h * k3[13], k4)
        # Lumped disturbance at the step start: true acceleration minus paper Eq. 20's for the command.
        lumped_max[0] = max(lumped_max[0], abs(k1[0] - 2.0 * (qx * qz + qw * qy) * ua + cx * vx))
        lumped_max[1] = max(lumped_max[1], abs(k1[1] - 2.0 * (qy * qz - qw * qx) * ua + cy * vy))
        lumped_max[2] = max(lumped_max[2], abs(k1[2] - (qw * qw - qx * qx - qy * qy + qz * qz) * ua + g + cz * vz))
        lumped_max[3] = max(lumped_max[3], abs(k1[7] - gx * q * r - up + rx * p_))
        lumped_max[4] = max(lumped_max[4], abs(k1[8] - gy * p_ * r - uq + ry * q))
        lumped_max[5] = max(lumped_max[5], abs(k1[9] - gz * p_ * q - ur + rz * r))
        x += h6 * (vx + 2.0 * (v2x + v3x) + v4x)
        y += h6 * (vy + 2.0 * (v2y + v3y) + v4y)
        z += h6 * (vz + 2.0 * (v2z + v3z) + v4z)
        vx += h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
        vy += h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        vz += h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
        qw += h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
        qx += h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
        qy += h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
        qz += h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
        norm = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * norm, qx * norm, qy * norm, qz * norm
        p_ += h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
        q += h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
        r += h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9])
        w1 += h6 * (k1[10] + 2.0 * (k2[10] + k3[10]) + k4[10])
        w2 += h6 * (k1[11] + 2.0 * (k2[11] + k3[11]) + k4[11])
        w3 += h6 * (k1[12] + 2.0 * (k2[12] + k3[12]) + k4[12])
        w4 += h6 * (k1[13] + 2.0 * (k2[13] + k3[13]) + k4[13])
    s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8] = x, y, z, vx, vy, vz, qw, qx, qy
    s[9], s[10], s[11], s[12], s[13], s[14], s[15], s[16] = qz, p_, q, r, w1, w2, w3, w4
