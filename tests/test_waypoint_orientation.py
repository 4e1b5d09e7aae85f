"""Orientation waypoints (robots.waypoints, issue 23): qw,qx,qy,qz columns → R_d(t) with analytic ω_d, ω̇_d,
tracked by the pose task on the fused step and the reference path alike."""

import warnings

import numpy as np
import pinocchio as pin
import pytest

from robots.waypoints import WaypointPath, periodic_spline, read_waypoint_table, waypoint_path

PTS = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.05, 0.05, 0.0], [0.0, 0.05, 0.02]])
# a small square with the hand turning about x, then y, then z (≈ 0.2–0.3 rad)
SQUARE = """x,y,z,qw,qx,qy,qz
0,0,0,1,0,0,0
0.05,0,0,0.9950042,0.0998334,0,0
0.05,0.05,0,0.9950042,0,0.0998334,0
0,0.05,0,0.9887711,0,0,0.1494381
"""


def _csv(tmp_path, text, name="ori.csv"):
    f = tmp_path / name
    f.write_text(text)
    return str(f)


def _random_path(seed=0, absolute=False, spread=0.8):
    rng = np.random.default_rng(seed)
    quats = np.array([pin.Quaternion(pin.exp3(rng.normal(size=3) * spread)).coeffs()[[3, 0, 1, 2]]
                      for _ in range(5)])
    pts = np.vstack([PTS, [[0.02, 0.03, 0.04]]])
    R0 = pin.exp3(np.array([0.3, -0.2, 0.1]))
    return WaypointPath(np.zeros(3), 10.0, periodic_spline(None, pts, 10.0), quats=quats, R0=R0,
                        absolute=absolute), quats, R0


def _vee_rate(path, t, h):
    """Central difference of R_d: ω ≈ log3(R(t + h) R(t − h)ᵀ) / 2h (base frame)."""
    return pin.log3(path.rotation_at(t + h)[0] @ path.rotation_at(t - h)[0].T) / (2 * h)


def test_omega_and_its_derivative_match_central_differences():
    path, _, _ = _random_path()
    h = 1e-5
    for t in np.linspace(0.13, 9.87, 23):
        _, om, dom = path.rotation_at(t)
        fd = _vee_rate(path, t, h)
        fdd = (path.rotation_at(t + h)[1] - path.rotation_at(t - h)[1]) / (2 * h)
        assert np.linalg.norm(fd - om) <= 1e-6 * np.linalg.norm(om), t
        assert np.linalg.norm(fdd - dom) <= 1e-6 * np.linalg.norm(dom), t


def test_small_rotations_take_the_series_branch_correctly():
    """Rotation vectors below θ = 0.02 (the Taylor branch of the SO(3) coefficients): same check."""
    path, _, _ = _random_path(seed=3, spread=0.004)
    h = 1e-5
    for t in np.linspace(0.2, 9.8, 9):
        _, om, dom = path.rotation_at(t)
        assert np.linalg.norm(_vee_rate(path, t, h) - om) <= 1e-6 * np.linalg.norm(om)
        fdd = (path.rotation_at(t + h)[1] - path.rotation_at(t - h)[1]) / (2 * h)
        assert np.linalg.norm(fdd - dom) <= 1e-6 * np.linalg.norm(dom)


def test_c1_at_the_knots_and_through_every_row():
    """R_d, ω_d (and ω̇_d: C²) are continuous across every knot, the period's end included; absolute placement
    passes through each row's orientation at its knot."""
    path, quats, _ = _random_path(absolute=True)
    knots = path.spline.x
    eps = 1e-9
    for i, tk in enumerate(knots):
        Rm, om_m, dom_m = path.rotation_at(tk - eps)
        Rp, om_p, dom_p = path.rotation_at(tk + eps)
        assert np.linalg.norm(pin.log3(Rp @ Rm.T)) < 1e-7
        assert np.linalg.norm(om_p - om_m) < 1e-6 * max(1.0, np.linalg.norm(om_p))
        assert np.linalg.norm(dom_p - dom_m) < 1e-5 * max(1.0, np.linalg.norm(dom_p))
        q = quats[i % len(quats)]
        Ri = pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix()
        assert np.linalg.norm(pin.log3(path.rotation_at(tk)[0] @ Ri.T)) < 1e-12


def test_relative_placement_starts_at_the_start_orientation():
    """Relative (default): R_d(t) = R_s(t) R_s(0)ᵀ R(q₀) — R_d(0) = R(q₀), ω_d the file's (base frame)."""
    rel, _, R0 = _random_path()
    ab, _, _ = _random_path(absolute=True)
    assert np.allclose(rel.rotation_at(0.0)[0], R0, atol=1e-14)
    for t in (1.1, 4.2, 7.7):
        Rr, om_r, dom_r = rel.rotation_at(t)
        Ra, om_a, dom_a = ab.rotation_at(t)
        assert np.allclose(Rr, Ra @ ab.rotation_at(0.0)[0].T @ R0, atol=1e-12)
        np.testing.assert_allclose(om_r, om_a, atol=1e-13)
        np.testing.assert_allclose(dom_r, dom_a, atol=1e-12)


def test_quaternion_rows_normalised_refused_and_sign_consistent(tmp_path):
    text = SQUARE.replace("0.9950042,0.0998334,0,0", "1.9900084,0.1996668,0,0")  # row 3: twice a unit
    with pytest.warns(UserWarning, match=r"row 3: the quaternion has norm 2"):
        _, _, quats, notes, _ = read_waypoint_table(_csv(tmp_path, text))
    assert len(notes) == 1 and np.allclose(np.linalg.norm(quats, axis=1), 1.0)
    with pytest.raises(ValueError, match=r"row 4: the quaternion .* has norm 0"):
        read_waypoint_table(_csv(tmp_path, SQUARE.replace("0.9950042,0,0.0998334,0", "0,0,0,0")))
    flipped = SQUARE.replace("0.9950042,0,0.0998334,0", "-0.9950042,-0,-0.0998334,-0")
    _, _, qf, _, _ = read_waypoint_table(_csv(tmp_path, flipped, "f.csv"))
    assert np.all(np.sum(qf[1:] * qf[:-1], axis=1) >= 0)  # made sign-consistent
    R0 = np.eye(3)
    a = waypoint_path(_csv(tmp_path, SQUARE, "a.csv"), np.zeros(3), 10.0, R0=R0)
    b = waypoint_path(_csv(tmp_path, flipped, "b.csv"), np.zeros(3), 10.0, R0=R0)
    np.testing.assert_array_equal(a.prm, b.prm)  # q and −q: the same path
    with pytest.raises(ValueError, match=r"row 3: the orientation is 180.0° from the first row's"):
        waypoint_path(_csv(tmp_path, SQUARE.replace("0.9950042,0.0998334,0,0", "0,1,0,0"), "c.csv"),
                      np.zeros(3), 10.0, R0=R0)
    with pytest.raises(ValueError, match=r"row 2 has 5 columns"):
        read_waypoint_table(_csv(tmp_path, "0,0,0,1,0,0,0\n1,0,0,1,0\n", "d.csv"))


def test_without_quaternion_columns_nothing_changes(tmp_path):
    """An x,y,z file gives today's parameter vector; the same file with orientations only appends its block."""
    plain = "\n".join(",".join(r.split(",")[:3]) for r in SQUARE.strip().splitlines()) + "\n"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = waypoint_path(_csv(tmp_path, plain, "p.csv"), np.zeros(3), 10.0)
    b = waypoint_path(_csv(tmp_path, SQUARE), np.zeros(3), 10.0, R0=np.eye(3))
    assert not a.has_orientation and b.has_orientation
    np.testing.assert_array_equal(b.prm[:a.prm.size], a.prm)
    with pytest.raises(ValueError, match="carries no orientations"):
        a.rotation_at(0.0)


def test_pose_with_qp_tracks_the_csv_orientation(tmp_path):
    """track="pose" with qp follows the file's orientations: max_orientation_error_rad is measured against
    R_d(t) (here checked independently with Pinocchio), and it is small; position-only tracking misses them."""
    from robots.control import Experiment, ExperimentConfig

    f = _csv(tmp_path, SQUARE)
    out = {}
    for track in ("pose", "position"):
        ex = Experiment(ExperimentConfig(model="qp", duration=2.0, path=f, track=track))
        r = ex.run()
        assert r.status == "done", r.message
        data = ex.robot.model.createData()
        errs = []
        for tk, qk in zip(r.t, r.q, strict=True):
            if not (np.isfinite(tk) and np.all(np.isfinite(qk))):
                continue
            pin.framesForwardKinematics(ex.robot.model, data, ex.robot.configuration(qk))
            Rd = ex.path.rotation_at(tk)[0]
            errs.append(np.linalg.norm(pin.log3(Rd @ data.oMf[ex.robot.ee_frame_id].rotation.T)))
        out[track] = r.summary()["max_orientation_error_rad"]
        assert out[track] == pytest.approx(max(errs), rel=1e-9)
        # against R(q₀) the target itself turns away by > 0.1 rad in 2 s
        R0 = ex.robot.ee_pose(ex.q0).rotation
        assert max(np.linalg.norm(pin.log3(ex.path.rotation_at(t)[0] @ R0.T)) for t in np.linspace(0, 2, 21)) > 0.1
    assert out["pose"] < 1e-4 < 0.05 < out["position"], out


def _gentle(square: str, k: float) -> str:
    """SQUARE with every turn scaled by k (rotation vectors × k)."""
    out = [square.splitlines()[0]]
    for row in square.strip().splitlines()[1:]:
        v = [float(c) for c in row.split(",")]
        r = pin.log3(pin.Quaternion(v[3], v[4], v[5], v[6]).toRotationMatrix()) * k
        q = pin.Quaternion(pin.exp3(r)).coeffs()
        out.append(",".join(str(c) for c in [*v[:3], q[3], q[0], q[1], q[2]]))
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("model", ["qp", "sptc-an-foznn"])
def test_fused_equals_reference_with_csv_orientations(tmp_path, model):
    """Bit for bit. (SPTC-AN-FOZNN diverges at step 6 on SQUARE's 0.2–0.3 rad turns, on both paths alike — an
    open finding, see docs/TASKS.md; it runs through the same file with the turns halved.)"""
    from robots.control import Experiment, ExperimentConfig
    from robots.workspace import K_POSE

    text = SQUARE if model == "qp" else _gentle(SQUARE, 0.5)
    cfg = ExperimentConfig(model=model, duration=0.3, path=_csv(tmp_path, text), track="pose")
    fused = Experiment(cfg)
    assert fused._fused is not None and fused.kqp.ws[K_POSE] == 2.0
    a = fused.run()
    b = Experiment(cfg, fused=False).run()
    assert a.status == b.status == "done" and a.steps == b.steps, (a.message, b.message)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.qdot, b.qdot)
