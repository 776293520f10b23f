//! FK, IK and FK + body Jacobian of the UR5 (issue 2's targets: 50 ns, 400 ns, 120 ns).
#![allow(clippy::approx_constant)] // 1.5708 rad is a taught joint value, not π/2
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, JointVector, fk, ik, jacobian};

fn kinematics(c: &mut Criterion) {
    let ur5 = DhModel::ur5();
    let pen = tool0_from_pen();
    let q = JointVector::from([2.7498, -1.0955, 1.6680, 0.9983, 1.5708, -1.9626]);
    let goal = fk::base_from_tool0(&ur5, &q);
    c.bench_function("fk", |b| {
        b.iter(|| fk::base_from_tool0(black_box(&ur5), black_box(&q)))
    });
    c.bench_function("ik", |b| {
        b.iter(|| ik::ik_tool0(black_box(&ur5), black_box(&goal), black_box(&q)))
    });
    c.bench_function("fk_jacobian", |b| {
        b.iter(|| jacobian::fk_with_body_jacobian(black_box(&ur5), black_box(&pen), black_box(&q)))
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
