"""``obstacles`` (ours, NOT in the paper): spheres kept at d_s from the arm, a velocity damper per pair.

For each capsule k of the arm's collision geometry (a segment [a_k, b_k] fixed in joint j_k's
frame, radius r_k; robots.collision) and each sphere o (centre c_o(t) = c₀ + v_o t, radius R_o;
robots.obstacles) the signed distance is

    d = ‖c − s‖ − R_o − r_k,   s = a + τ (b − a),   τ = clip((c − a)·(b − a) / ‖b − a‖², 0, 1)

(point–segment distance; s is the capsule axis's witness point), and the row is the
**velocity-damper inequality** of Faverjon and Tournassoud (ICRA 1987), in the form of Kanoun,
Lamiraux and Wieber (IEEE T-RO 2011) — mink's ``CollisionAvoidanceLimit`` has the same form
(−n̂ᵀ(J₂ − J₁) q̇ ≤ ξ (d − d_s)):

    ḋ ≥ −ξ (d − d_s),   ḋ = n̂ᵀ (ċ − J_s(q) q̇),   n̂ = (c − s)/‖c − s‖
    ⇔   n̂ᵀ J_s q̇ ≤ ξ (d − d_s) + n̂ᵀ ċ                         (a row of C q̇ ≤ d)

J_s is the 3×n Jacobian of the link point at s (world frame: J_v − [s]× J_ω on the support of
j_k); a moving sphere adds n̂ᵀċ (its own velocity) to ḋ. ξ = ``obstacle_gain`` [1/s], d_s =
``safety_distance`` [m]. Time derivatives (analytic, along q̇ = x; tests/test_tasks.py checks them
against central differences):

    ṡ = ȧ + τ̇ (b − a) + τ (ḃ − ȧ)   (ȧ = v_j + ω_j × a; τ̇ = 0 when τ is clipped)
    ṅ = (ṙ − n̂ (n̂·ṙ)) / ‖r‖,  r = c − s,  ṙ = ċ − ṡ
    Ċ_row = ṅᵀ J_s + n̂ᵀ (J̇_v − [s]× J̇_ω − [ṡ]× J_ω),   ḋ_row = ξ n̂·ṙ + ṅ·ċ   (c̈ = 0)

The witness velocity ṡ is the one of the geometric closest point (it slides along the axis); its
sliding part τ̇(b − a) is orthogonal to n̂ inside the segment, so ḋ = n̂·ṙ holds in both cases.
At ‖c − s‖ < 1e-12 (a sphere's centre on a capsule axis) n̂ is undefined: the row is 0 ≤ ξ(d − d_s)
+ 0 (no direction to push along; the clearance readout shows the contact).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NAME = "obstacles"
CAP_COLS = 9  # a capsule's packed row: joint id, ncols (support columns 0..ncols−1), a (3), b (3), r
JD_COLS = 18  # a capsule's joint data: R (9, row-major), o (3), v (3), ω (3) (world frame, Pinocchio)


def pack_capsules(capsules, model) -> np.ndarray:
    """(k, CAP_COLS): rows [joint, ncols, a, b, r] of ``capsules`` (joint id, a, b, radius in the joint's
    frame). ncols: the velocity columns of the joints that move joint j (a serial chain: idx_v + nv)."""
    rows = []
    for j, a, b, r in capsules:
        jm = model.joints[int(j)]
        ncols = max(0, jm.idx_v + jm.nv) if int(j) > 0 else 0  # joint 0: the fixed base (no column moves it)
        rows.append([float(j), float(ncols), *np.asarray(a, float), *np.asarray(b, float), float(r)])
    return np.array(rows, dtype=np.float64).reshape(-1, CAP_COLS)


def gather_joint_data(data, caps: np.ndarray, jd: np.ndarray) -> None:
    """jd ← each capsule's joint placement and world-frame velocity from Pinocchio's Data (the
    reference path; the fused step reads the same memory through addresses, robots.fused)."""
    for k in range(caps.shape[0]):
        j = int(caps[k, 0])
        M = data.oMi[j]
        jd[k, 0:9] = M.rotation.reshape(9)
        jd[k, 9:12] = M.translation
        jd[k, 12:18] = data.ov[j].vector


@njit(cache=True, nogil=True)
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, nogil=True)
def obstacle_rows(caps, jd, obs, t, gain, ds, Jw, dJw, x, C, dC, d, dd, row0, dist):
    """Rows row0 … row0 + k·m − 1 of C, Ċ, d, ḋ (capsule-major: pair (k, o) is row row0 + k m + o);
    dist[k m + o] ← the pair's distance d. Returns min d (inf without pairs)."""
    ncap, nobs, n = caps.shape[0], obs.shape[0], x.shape[0]
    nx = C.shape[1]
    best = math.inf
    for k in range(ncap):
        R = jd[k, 0:9]
        ox, oy, oz = jd[k, 9], jd[k, 10], jd[k, 11]
        vx, vy, vz = jd[k, 12], jd[k, 13], jd[k, 14]
        wx, wy, wz = jd[k, 15], jd[k, 16], jd[k, 17]
        al, bl = caps[k, 2:5], caps[k, 5:8]
        ax = R[0] * al[0] + R[1] * al[1] + R[2] * al[2] + ox
        ay = R[3] * al[0] + R[4] * al[1] + R[5] * al[2] + oy
        az = R[6] * al[0] + R[7] * al[1] + R[8] * al[2] + oz
        bx = R[0] * bl[0] + R[1] * bl[1] + R[2] * bl[2] + ox
        by = R[3] * bl[0] + R[4] * bl[1] + R[5] * bl[2] + oy
        bz = R[6] * bl[0] + R[7] * bl[1] + R[8] * bl[2] + oz
        cx, cy, cz = _cross(wx, wy, wz, ax, ay, az)
        adx, ady, adz = vx + cx, vy + cy, vz + cz  # ȧ = v + ω × a
        cx, cy, cz = _cross(wx, wy, wz, bx, by, bz)
        bdx, bdy, bdz = vx + cx, vy + cy, vz + cz
        ux, uy, uz = bx - ax, by - ay, bz - az
        udx, udy, udz = bdx - adx, bdy - ady, bdz - adz
        uu = ux * ux + uy * uy + uz * uz
        ncols = int(caps[k, 1])
        rk = caps[k, 8]
        for o in range(nobs):
            row = row0 + k * nobs + o
            cvx, cvy, cvz = obs[o, 4], obs[o, 5], obs[o, 6]
            qx, qy, qz = obs[o, 0] + cvx * t, obs[o, 1] + cvy * t, obs[o, 2] + cvz * t
            cax, cay, caz = qx - ax, qy - ay, qz - az
            tau, taud = 0.0, 0.0
            if uu > 0.0:
                num = cax * ux + cay * uy + caz * uz
                tau = num / uu
                if tau <= 0.0:
                    tau = 0.0
                elif tau >= 1.0:
                    tau = 1.0
                else:
                    numd = ((cvx - adx) * ux + (cvy - ady) * uy + (cvz - adz) * uz
                            + cax * udx + cay * udy + caz * udz)
                    uud = 2.0 * (ux * udx + uy * udy + uz * udz)
                    taud = numd / uu - num * uud / (uu * uu)
            sx, sy, sz = ax + tau * ux, ay + tau * uy, az + tau * uz
            sdx = adx + taud * ux + tau * udx
            sdy = ady + taud * uy + tau * udy
            sdz = adz + taud * uz + tau * udz
            rx, ry, rz = qx - sx, qy - sy, qz - sz
            L = math.sqrt(rx * rx + ry * ry + rz * rz)
            dv = L - obs[o, 3] - rk
            dist[k * nobs + o] = dv
            if dv < best:
                best = dv
            for c in range(nx):
                C[row, c] = 0.0
                dC[row, c] = 0.0
            if L < 1e-12:
                d[row] = gain * (dv - ds)
                dd[row] = 0.0
                continue
            nxh, nyh, nzh = rx / L, ry / L, rz / L
            rdx, rdy, rdz = cvx - sdx, cvy - sdy, cvz - sdz
            nr = nxh * rdx + nyh * rdy + nzh * rdz  # ḋ along x
            ndx, ndy, ndz = (rdx - nxh * nr) / L, (rdy - nyh * nr) / L, (rdz - nzh * nr) / L
            for c in range(min(ncols, n)):
                jwx, jwy, jwz = Jw[3, c], Jw[4, c], Jw[5, c]
                ex, ey, ez = _cross(sx, sy, sz, jwx, jwy, jwz)
                jpx, jpy, jpz = Jw[0, c] - ex, Jw[1, c] - ey, Jw[2, c] - ez  # J_s column: J_v − s × J_ω
                fx, fy, fz = _cross(sx, sy, sz, dJw[3, c], dJw[4, c], dJw[5, c])
                gx, gy, gz = _cross(sdx, sdy, sdz, jwx, jwy, jwz)
                djx, djy, djz = dJw[0, c] - fx - gx, dJw[1, c] - fy - gy, dJw[2, c] - fz - gz
                C[row, c] = nxh * jpx + nyh * jpy + nzh * jpz
                dC[row, c] = ndx * jpx + ndy * jpy + ndz * jpz + nxh * djx + nyh * djy + nzh * djz
            d[row] = gain * (dv - ds) + (nxh * cvx + nyh * cvy + nzh * cvz)
            dd[row] = gain * nr + (ndx * cvx + ndy * cvy + ndz * cvz)
    return best


STANDIN_RADIUS = 0.06  # m: the stand-in capsules' radius (a Panda link is ~0.06 m thick)


def standin_capsules(model, ee_frame_id: int | None = None) -> list[tuple[int, np.ndarray, np.ndarray, float]]:
    """A crude stand-in for robots.collision.arm_capsules (tests of the rows' algebra only): one capsule per
    moving joint j, from its origin to the next joint's origin (in j's frame; the last joint: to the
    end-effector frame), radius STANDIN_RADIUS. It does NOT enclose the URDF meshes."""
    caps = []
    for j in range(1, model.njoints):
        children = [c for c in range(j + 1, model.njoints) if model.parents[c] == j]
        if children:
            b = model.jointPlacements[children[0]].translation.copy()
        elif ee_frame_id is not None and model.frames[ee_frame_id].parentJoint == j:
            b = model.frames[ee_frame_id].placement.translation.copy()
        else:
            b = np.array([0.0, 0.0, 0.1])
        caps.append((j, np.zeros(3), b, STANDIN_RADIUS))
    return caps


def arm_capsules_for(robot) -> list[tuple[int, np.ndarray, np.ndarray, float]]:
    """The arm's collision capsules as (joint id, a, b, radius) in the joint's frame: robots.collision's
    capsules, which enclose the URDF's collision meshes, except those of the fixed base (joint 0): no
    joint moves them, so their rows would hold no q̇ (a sphere near the base is refused up front,
    robots.obstacles.check_base_clear; the coal clearance still measures the base's meshes)."""
    from ..collision import arm_capsules

    return [(int(c.joint), np.asarray(c.a, float), np.asarray(c.b, float), float(c.radius))
            for c in arm_capsules(robot) if int(c.joint) > 0]


def check_path_clear(path, spheres, cfg, samples: int = 4000) -> list[str]:
    """An obstacle within d_s = safety_distance of the end-effector path w(t), t ∈ [0, T]: ValueError with
    where and when (hard task), or a warning (task="soft" relaxes the task and keeps the clearance)."""
    ts = np.linspace(0.0, cfg.duration, max(2, min(samples, cfg.steps + 1)))
    w = np.array([path.at(float(t))[0] for t in ts])
    out = []
    for i, s in enumerate(spheres, start=1):
        c = np.asarray(s.center)[None, :] + ts[:, None] * np.asarray(s.velocity)[None, :]
        gap = np.linalg.norm(w - c, axis=1) - s.radius
        k = int(np.argmin(gap))
        if gap[k] < cfg.safety_distance:
            msg = (f"obstacles: obstacle {i} at t = {ts[k]:.1f} s, {gap[k] * 1e3:.0f} mm from the end-effector "
                   f"path (safety_distance = {cfg.safety_distance * 1e3:g} mm)")
            if cfg.task != "soft":
                raise ValueError(msg + ": the path cannot be followed and cleared; move the obstacle, or run "
                                       "--task soft (relaxes the task, keeps the clearance, reports the lag)")
            out.append(msg + ": the soft task will lag the path there (task_lag_s)")
    return out
