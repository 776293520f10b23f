//! FK, IK and FK + body Jacobian of the UR5 over 4,096 seeded random configurations, each
//! joint uniform in [−π, π] (IK: the poses of those configurations, each solved near the
//! next configuration): one fixed input would flatter the branch predictor. Each benchmark
//! iteration is one call; the inputs cycle.
use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use urdraw_bench::random_configurations;
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, fk, ik, jacobian};

fn kinematics(c: &mut Criterion) {
    let ur5 = DhModel::ur5();
    let pen = tool0_from_pen();
    let qs = random_configurations(4096);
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

/// The batch calls over 10,000 random configurations (and their poses); criterion reports
/// the time of the whole batch and, from the throughput, per configuration.
fn batches(c: &mut Criterion) {
    let ur5 = DhModel::ur5();
    let pen = tool0_from_pen();
    let flange = urdraw_kin::Pose::identity();
    let qs = random_configurations(10_000);
    let goals = urdraw_kin::fk_batch(&ur5, &flange, &qs);
    let mut hints = qs.clone();
    hints.rotate_left(1);
    let mut group = c.benchmark_group("batch");
    group.throughput(Throughput::Elements(qs.len() as u64));
    group.bench_function("fk", |b| {
        b.iter(|| urdraw_kin::fk_batch(black_box(&ur5), black_box(&flange), black_box(&qs)))
    });
    group.bench_function("ik", |b| {
        b.iter(|| {
            urdraw_kin::ik_batch(
                black_box(&ur5),
                black_box(&flange),
                black_box(&goals),
                black_box(&hints),
            )
        })
    });
    group.bench_function("fk_jacobian", |b| {
        b.iter(|| urdraw_kin::jacobian_batch(black_box(&ur5), black_box(&pen), black_box(&qs)))
    });
    group.finish();
}

criterion_group!(benches, kinematics, batches);
criterion_main!(benches);
