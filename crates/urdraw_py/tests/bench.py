"""Timings of urdraw's Python kinematics against the issue's targets, and of PyPI's
ur-analytic-ik on the same poses (not a test: run `python crates/urdraw_py/tests/bench.py`).
Best of 20 repetitions over 10,000 seeded random UR5e configurations."""

import timeit

import numpy as np

import urdraw

N = 10_000
model = urdraw.Model("ur5e")
q = np.random.default_rng(7).uniform(-np.pi, np.pi, size=(N, 6))
poses = model.fk(q)


def best(f, number=1, repeat=20):
    return min(timeit.repeat(f, number=number, repeat=repeat)) / number


fk_batch = best(lambda: model.fk(q))
ik_batch = best(lambda: model.ik(poses))
nearest_batch = best(lambda: model.ik_nearest(poses, q))
k = iter(range(10**9))
single = best(lambda: model.ik_nearest(poses[next(k) % N], q[0]), number=2000, repeat=10)
fk_single = best(lambda: model.fk(q[0]), number=2000, repeat=10)
print(f"batch FK, {N:,} configurations:    {fk_batch * 1e3:7.2f} ms  (target <= 0.3 ms)")
print(f"batch IK, {N:,} poses (all 8):     {ik_batch * 1e3:7.2f} ms  (target <= 2 ms)")
print(f"batch ik_nearest, {N:,} poses:      {nearest_batch * 1e3:7.2f} ms")
print(f"single ik_nearest call:             {single * 1e6:7.2f} us  (target <= 2 us)")
print(f"single fk call:                     {fk_single * 1e6:7.2f} us")
try:
    from ur_analytic_ik import ur5e

    py_poses = [np.ascontiguousarray(p) for p in poses]
    loop = best(lambda: [ur5e.inverse_kinematics(p) for p in py_poses], repeat=3)
    one = best(lambda: ur5e.inverse_kinematics(py_poses[0]), number=2000, repeat=10)
    print(f"ur-analytic-ik: {N:,} poses as a Python loop {loop * 1e3:7.2f} ms; one call {one * 1e6:.2f} us")
except ImportError:
    print("ur-analytic-ik is not installed: no comparison")
