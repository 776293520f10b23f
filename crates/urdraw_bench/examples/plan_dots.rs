//! Plans the dots picture's drawing (the `trajectory/dots` benchmark's) `N` times and prints
//! the planned drawing time: `plan_dots N`. For instruction counts, which do not depend on the
//! machine's load, run it under callgrind twice and subtract: one plan is
//! `Ir(plan_dots 1) − Ir(plan_dots 0)` (`0` prepares the picture and plans nothing).
//!
//! ```sh
//! cargo build --release -p urdraw_bench --example plan_dots
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/plan_dots 1
//! ```
use urdraw_bench::dots_picture;
use urdraw_control::controller::StepContext;
use urdraw_control::plan::{self, Placement};
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::{MotionLimits, PathOptions, task_t, trajectory};
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, JointVector, fk, ik};
use urdraw_path::drawing::{Drawing, Pipeline};
use urdraw_path::picture::{self, PictureOptions};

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
    // The benchmark's set-up: the default board, the picture's strokes ordered, the pen above
    // the first stroke's start.
    let at = |q: &JointVector| fk::base_from_tcp(&model, &pen, q).translation();
    let board = plan::board_from_points(
        &at(&task_t::default_start_joints()),
        &at(&task_t::default_end_joints()),
        None,
    )?;
    let placement = Placement {
        board,
        pen_rotation: plan::pen_down_rotation(&board),
        pen_up_m: 0.05,
        height_map: None,
    };
    let strokes = picture::strokes(&dots_picture(), &PictureOptions::default())?;
    let ordered = Pipeline::default().run(&Drawing::new(strokes))?;
    let first = ordered
        .strokes
        .first()
        .and_then(|s| s.first())
        .ok_or("no strokes")?;
    let above = placement.pose_at(*first, 0.05);
    let q = task_t::default_start_joints();
    let (q_above, _) = ik::select_nearest(
        &ik::ik_tcp(&model, &pen, &above, &q),
        &q,
        model.limits(),
        |_| true,
    )
    .ok_or("the pen above the first stroke is out of reach")?;
    let plan = plan::from_strokes(&placement, &ordered.strokes, &above);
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
