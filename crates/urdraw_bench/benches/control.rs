//! Control benchmarks (issues 3 and 12): one RR step and one tracked RR tick (the reference
//! sampled, the step taken; target ≤ 1 µs) over 4,096 seeded varied inputs, time-parametrising
//! the 2,116-stroke dots picture's drawing (target ≤ 200 ms) and the 1024×1024 photograph's, and the whole default
//! `draw t --method all` on the simulator as the CLI runs it: one preflight, three runs
//! (target ≤ 50 ms).
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use urdraw_bench::{PicturePlan, dots_picture, picture_plan, synthetic_photo};
use urdraw_control::controller::{self, ControllerOptions, Method, StepContext};
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::session::Session;
use urdraw_control::task_t;
use urdraw_control::tracking;
use urdraw_control::trajectory::{self, Sampler};
use urdraw_control::{DriveOptions, NullSink, RunStatus};
use urdraw_control::{MotionLimits, PathOptions};
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, JointVector, Pose, Vec3, fk, ik};
use urdraw_robot::sim::{SimConfig, SimRobot};

/// 4,096 seeded joint configurations around the T's start (each joint ±0.3 rad).
fn varied(q0: &JointVector) -> Vec<JointVector> {
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    (0..4096)
        .map(|_| q0 + JointVector::from_fn(|_, _| 0.6 * next()))
        .collect()
}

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
    let options = ControllerOptions::default();
    // RR steps from varied joints to a goal 1 mm off the pen.
    let inputs: Vec<(JointVector, Pose<_, _>)> = varied(&q)
        .into_iter()
        .map(|qi| {
            let here = fk::base_from_tcp(&model, &pen, &qi);
            let goal = Pose::from_parts(
                here.translation() + Vec3::new(0.001, 0.0, 0.0),
                *here.rotation(),
            );
            (qi, goal)
        })
        .collect();
    let mut k = 0;
    c.bench_function("rr_step", |b| {
        b.iter(|| {
            let (qi, goal) = &inputs[k % inputs.len()];
            k += 1;
            controller::rr_step(black_box(&options), &ctx, black_box(qi), black_box(goal))
        })
    });

    // Tracked RR ticks at 4,096 seeded instants of the default T's trajectory: the
    // reference sampled (from the sampler's place one tick before), then the step.
    let start = fk::base_from_tcp(&model, &pen, &task_t::default_start_joints());
    let end = fk::base_from_tcp(&model, &pen, &task_t::default_end_joints());
    let plan_t = task_t::plan_t(&start, &end, 0.02).expect("plan");
    let drive = DriveOptions::new(Method::Rr);
    let traj = trajectory::plan_trajectory(
        &ctx,
        &plan_t,
        &q,
        &drive.limits,
        &drive.path_options(),
        drive.det_margin,
    )
    .expect("trajectory");
    let dt = drive.tick_secs;
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut ticks = Vec::with_capacity(4096);
    while ticks.len() < 4096 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let mv = &traj.moves[(state % traj.moves.len() as u64) as usize];
        let duration = mv.profile.duration_secs();
        let t = dt + (state >> 20) as f64 / (1u64 << 44) as f64 * (duration - dt);
        let mut sampler = Sampler::new(mv);
        let last = sampler.at(t - dt);
        let solutions = ik::ik_tcp(&model, &pen, &last.pose, &q);
        let Some((q_last, _)) = ik::select_nearest(&solutions, &mv.q_end, model.limits(), |_| true)
        else {
            continue;
        };
        ticks.push((sampler, t, q_last, last));
    }
    let mut k = 0;
    c.bench_function("rr_tick", |b| {
        b.iter(|| {
            let (sampler, t, q_last, last) = &ticks[k % ticks.len()];
            k += 1;
            let mut sampler = sampler.clone();
            let target = sampler.at(black_box(*t));
            tracking::rr_tick(&ctx, &drive, black_box(q_last), last, &target)
        })
    });

    // The test pictures' drawings on the default board, time-parametrised: the dots (2,116
    // strokes, the target) and the photograph.
    let (limits, paths) = (MotionLimits::default(), PathOptions::default());
    let mut group = c.benchmark_group("trajectory");
    group.sample_size(10);
    for (name, picture) in [
        ("dots", dots_picture()),
        ("photo_1024", synthetic_photo(1024, 1024)),
    ] {
        let PicturePlan {
            plan: plan_picture,
            q_above,
            strokes,
        } = picture_plan(&model, &pen, &picture).expect("picture plan");
        let traj =
            trajectory::plan_trajectory(&ctx, &plan_picture, &q_above, &limits, &paths, 1e-4)
                .expect("picture trajectory");
        eprintln!(
            "{name}: {strokes} strokes, {} grid points, {:.1} s planned ({:.1} s time-optimal)",
            traj.grid_points,
            traj.duration_secs(),
            traj.time_optimal_secs()
        );
        group.bench_function(name, |b| {
            b.iter(|| {
                trajectory::plan_trajectory(
                    &ctx,
                    black_box(&plan_picture),
                    &q_above,
                    &limits,
                    &paths,
                    1e-4,
                )
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("draw_t");
    group.sample_size(20);
    let methods = [Method::Ik, Method::Rr, Method::Jt].map(DriveOptions::new);
    group.bench_function("all", |b| {
        b.iter(|| {
            let plan = task_t::plan_t(&start, &end, 0.02).expect("plan");
            let session = Session {
                ctx: ctx.clone(),
                plan: &plan,
                q_start: q,
                methods: &methods,
            };
            let prepared = session.preflight().expect("preflight");
            let mut ok = true;
            for options in &methods {
                let config = SimConfig {
                    board: Some(plan.board),
                    ..SimConfig::default()
                };
                let mut robot = SimRobot::new(model.clone(), pen, q, config).expect("sim");
                let run = session
                    .run(&prepared, &mut robot, options, &mut NullSink)
                    .expect("run");
                ok &= run.report.status == RunStatus::Ok;
            }
            assert!(ok);
        })
    });
    group.finish();
}

criterion_group!(benches, control);
criterion_main!(benches);
