"""urdraw's Python kinematics: identities over seeded random configurations, agreement with
PyPI's ur-analytic-ik, and errors that name the argument."""

import numpy as np
import pytest

import urdraw

N = 10_000


def random_joints(seed, n=N):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, size=(n, 6))


@pytest.mark.parametrize("name", ["ur5", "ur5e"])
def test_every_solution_reproduces_its_pose(name):
    model = urdraw.Model(name)
    q = random_joints(1)
    poses = model.fk(q)
    assert poses.shape == (N, 4, 4)
    sols, valid = model.ik(poses, hint=q)
    assert sols.shape == (N, 8, 6) and valid.shape == (N, 8)
    # Random configurations: eight solutions mostly (fewer where a branch cannot reach).
    assert valid.any(axis=1).all() and valid.mean() > 0.8
    back = model.fk(sols[valid])
    target = np.repeat(poses[:, None], 8, axis=1)[valid]
    err = np.abs(back - target).max()
    assert err <= 1e-12, err
    # The configuration the pose came from is among its solutions (2π-aware).
    diff = np.angle(np.exp(1j * (sols - q[:, None, :])))
    hit = np.where(valid, np.abs(diff).max(axis=2), np.inf).min(axis=1)
    assert np.quantile(hit, 0.999) < 1e-9


@pytest.mark.parametrize("name", ["ur5", "ur5e"])
def test_solution_sets_equal_ur_analytic_ik(name):
    uaik = pytest.importorskip("ur_analytic_ik", reason="the test venv installs ur-analytic-ik")
    theirs_module = getattr(uaik, name)
    model = urdraw.Model(name)
    q = random_joints(2)
    poses = model.fk(q)
    # The same base and flange frames: the FK agree.
    for k in range(20):
        assert np.abs(theirs_module.forward_kinematics(*q[k]) - poses[k]).max() < 1e-12
    sols, valid = model.ik(poses, hint=q)
    wrap = lambda a: np.angle(np.exp(1j * a))
    checked = 0
    for k in range(N):
        ours = wrap(sols[k][valid[k]])
        theirs = np.array(theirs_module.inverse_kinematics(np.ascontiguousarray(poses[k])))
        if len(theirs) == 0:
            continue
        theirs = wrap(theirs)
        assert len(theirs) == len(ours), (k, len(theirs), len(ours))
        # Each of theirs has one of ours within 1e-9 rad, and the other way round.
        d = np.abs(wrap(theirs[:, None, :] - ours[None, :, :])).max(axis=2)
        assert d.min(axis=1).max() < 1e-9, (k, d.min(axis=1).max())
        assert d.min(axis=0).max() < 1e-9, (k, d.min(axis=0).max())
        checked += 1
    assert checked > 0.99 * N


def test_nearest_single_and_batched_agree():
    model = urdraw.Model("ur5")
    q = random_joints(3, 100)
    poses = model.fk(q)
    near = q + 0.01
    batch = model.ik_nearest(poses, near)
    for k in range(100):
        single = model.ik_nearest(poses[k], near[k])
        assert single is not None and np.allclose(single, batch[k], atol=0, rtol=0)
        assert np.abs(single - q[k]).max() < 1e-9
    # An unreachable pose: None, or a NaN row in a batch.
    far = np.eye(4)
    far[0, 3] = 5.0
    assert model.ik_nearest(far, q[0]) is None
    assert np.isnan(model.ik_nearest(np.stack([far, poses[0]]), q[:2])[0]).all()


def test_large_batches_split_among_the_cores_equal_the_single_calls():
    # 10,000 rows: split into one part per core (from 4,096 rows), every row where it belongs.
    model = urdraw.Model("ur5")
    q = random_joints(4)
    poses = model.fk(q)
    near = q + 0.01
    sols, valid = model.ik(poses, hint=q)
    nearest = model.ik_nearest(poses, near)
    for k in range(N):
        s, v = model.ik(poses[k], hint=q[k])
        assert np.array_equal(v, valid[k]), k
        assert np.array_equal(s[v], sols[k][v]) and np.isnan(sols[k][~v]).all(), k
        assert np.array_equal(model.ik_nearest(poses[k], near[k]), nearest[k]), k


def test_jacobians_match_finite_differences():
    model = urdraw.Model("ur5e", tcp=np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.15], [0, 0, 0, 1.0]]))
    rng = np.random.default_rng(4)
    for q in rng.uniform(-np.pi, np.pi, size=(50, 6)):
        jb = model.jacobian(q)
        t0 = model.fk(q)
        h = 1e-7
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            t1 = model.fk(q + dq)
            # The body twist: T0⁻¹ dT / h, its translation and rotation parts.
            d = np.linalg.solve(t0, t1 - t0) / h
            v, w = d[:3, 3], np.array([d[2, 1], d[0, 2], d[1, 0]])
            assert np.abs(jb[:3, j] - v).max() < 1e-5
            assert np.abs(jb[3:, j] - w).max() < 1e-5
    assert model.jacobian(rng.uniform(-1, 1, size=(7, 6)), spatial=True).shape == (7, 6, 6)


def test_bad_input_raises_value_error_naming_the_argument():
    model = urdraw.Model("ur5")
    with pytest.raises(ValueError, match="q: expected shape"):
        model.fk(np.zeros(5))
    with pytest.raises(ValueError, match="q: .*not a finite number"):
        model.fk([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="q: not an array of numbers"):
        model.fk(["a"] * 6)
    with pytest.raises(ValueError, match=r"T\[1\]: "):
        model.ik(np.stack([np.eye(4), 2 * np.eye(4)]))
    with pytest.raises(ValueError, match="T: expected shape"):
        model.ik(np.eye(3))
    with pytest.raises(ValueError, match="hint: 1 rows for 2 poses"):
        model.ik(np.stack([np.eye(4)] * 2), hint=np.zeros((1, 6)))
    with pytest.raises(ValueError, match="name: "):
        urdraw.Model("ur99")
    assert model.branch_of([0.3, -1.2, 1.4, -1.6, -1.5, 0.7]) in urdraw.BRANCHES


def test_frames_and_the_tcp_are_rigid_transforms_of_base():
    model = urdraw.Model("ur5e")
    q = random_joints(3, 1000)
    in_base = model.fk(q)
    # The last row of every pose, and of the TCP, is [0 0 0 1].
    assert np.array_equal(in_base[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (1000, 1)))
    tcp = model.tcp
    assert tcp.shape == (4, 4) and np.array_equal(tcp[3], [0.0, 0.0, 0.0, 1.0])

    def rz(angle):
        c, s = np.cos(angle), np.sin(angle)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    # base_link = Rz(π)·base; table = Rz(π/4)ᵀ·base_link.
    base_link = model.fk(q, frame="base_link")
    assert np.abs(base_link - rz(np.pi) @ in_base).max() <= 1e-12
    table = model.fk(q, frame="table")
    assert np.abs(table - rz(-np.pi / 4) @ rz(np.pi) @ in_base).max() <= 1e-12
    # A single configuration gives the batch's row.
    assert np.array_equal(model.fk(q[7]), in_base[7])
    # IK in a frame inverts FK in that frame.
    sols, valid = model.ik(table, hint=q, frame="table")
    back = model.fk(sols[valid], frame="table")
    target = np.repeat(table[:, None], 8, axis=1)[valid]
    assert np.abs(back - target).max() <= 1e-12
