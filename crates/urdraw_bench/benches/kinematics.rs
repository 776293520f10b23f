//! FK, IK and FK + body Jacobian of the UR5 over 4,096 seeded random configurations, each
//! joint uniform in [−π, π] (IK: the poses of those configurations, each solved near the
//! next configuration): one fixed input would flatter the branch predictor. Each benchmark
//! iteration is one call; the inputs cycle.
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, JointVector, fk, ik, jacobian};

/// 4,096 configurations, each joint uniform in [−π, π] (xorshift64, a fixed seed).
fn random_configurations() -> Vec<JointVector> {
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..4096)
        .map(|_| JointVector::from_fn(|_, _| std::f64::consts::PI * (2.0 * next() - 1.0)))
        .collect()
}

fn kinematics(c: &mut Criterion) {
    let ur5 = DhModel::ur5();
    let pen = tool0_from_pen();
    let qs = random_configurations();
    let goals: Vec<_> = qs.iter().map(|q| fk::base_from_tool0(&ur5, q)).collect();
    let n = qs.len();
    c.bench_function("fk", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % n;
            fk::base_from_tool0(black_box(&ur5), black_box(&qs[k]))
        })
    });
    c.bench_function("ik", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % n;
            ik::ik_tool0(
                black_box(&ur5),
                black_box(&goals[k]),
                black_box(&qs[(k + 1) % n]),
            )
        })
    });
    c.bench_function("fk_jacobian", |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % n;
            jacobian::fk_with_body_jacobian(black_box(&ur5), black_box(&pen), black_box(&qs[k]))
        })
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
