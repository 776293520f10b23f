//! One RR step (target ≤ 1 µs) and the whole default `draw t --method all` on the simulator
//! (target ≤ 50 ms), issue 3.
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use urdraw_control::controller::{self, ControllerOptions, Method, StepContext};
use urdraw_control::driver::{self, DriveOptions, NullSink, RunStatus};
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::task_t;
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, Pose, Vec3, fk};
use urdraw_robot::sim::{SimConfig, SimRobot};

fn control(c: &mut Criterion) {
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext {
        model: &model,
        tool0_from_tcp: &pen,
        safety: &safety,
    };
    let q = task_t::default_start_joints();
    let here = fk::base_from_tcp(&model, &pen, &q);
    let goal = Pose::from_parts(
        here.translation() + Vec3::new(0.001, 0.0, 0.0),
        *here.rotation(),
    );
    let options = ControllerOptions::default();
    c.bench_function("rr_step", |b| {
        b.iter(|| controller::rr_step(black_box(&options), &ctx, black_box(&q), black_box(&goal)))
    });

    let start = fk::base_from_tcp(&model, &pen, &task_t::default_start_joints());
    let end = fk::base_from_tcp(&model, &pen, &task_t::default_end_joints());
    let mut group = c.benchmark_group("draw_t");
    group.sample_size(20);
    group.bench_function("all", |b| {
        b.iter(|| {
            let plan = task_t::plan_t(&start, &end, 0.02).expect("plan");
            let mut ok = true;
            for method in [Method::Ik, Method::Rr, Method::Jt] {
                let options = DriveOptions::new(method);
                driver::preflight(&ctx, &plan, &options, &q).expect("preflight");
                let config = SimConfig {
                    board: Some(plan.board),
                    ..SimConfig::default()
                };
                let mut robot = SimRobot::new(model.clone(), pen, q, config).expect("sim");
                let report = driver::run(&mut robot, &ctx, &plan, &options, &mut NullSink);
                ok &= report.status == RunStatus::Ok;
            }
            assert!(ok);
        })
    });
    group.finish();
}

criterion_group!(benches, control);
criterion_main!(benches);
