//! Plans the dots picture's drawing (the `trajectory/dots` benchmark's) `N` times and prints
//! the planned drawing time: `plan_dots N`. For instruction counts, which do not depend on the
//! machine's load, run it under callgrind twice and subtract: one plan is
//! `Ir(plan_dots 1) − Ir(plan_dots 0)` (`0` prepares the picture and plans nothing).
//!
//! ```sh
//! cargo build --release -p urdraw_bench --example plan_dots
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/plan_dots 1
//! ```
use urdraw_bench::{PicturePlan, dots_picture, picture_plan};
use urdraw_control::controller::StepContext;
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::{MotionLimits, PathOptions, trajectory};
use urdraw_kin::DhModel;
use urdraw_kin::model::tool0_from_pen;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let usage = "usage: plan_dots N (the number of plans, 0 or more)";
    let runs: usize = match std::env::args().nth(1) {
        Some(n) => n
            .parse()
            .map_err(|_| format!("{usage}: not a count: {n}"))?,
        None => return Err(usage.into()),
    };
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext {
        model: &model,
        tool0_from_tcp: &pen,
        safety: &safety,
    };
    // The benchmark's set-up.
    let PicturePlan { plan, q_above, .. } = picture_plan(&model, &pen, &dots_picture())?;
    let (limits, options) = (MotionLimits::default(), PathOptions::default());
    for _ in 0..runs {
        let planned = trajectory::plan_trajectory(&ctx, &plan, &q_above, &limits, &options, 1e-4)?;
        println!(
            "{} grid points, {:.3} s planned ({:.3} s time-optimal)",
            planned.grid_points,
            planned.duration_secs(),
            planned.time_optimal_secs()
        );
    }
    Ok(())
}
