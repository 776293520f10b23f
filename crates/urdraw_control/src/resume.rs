//! Finishing an interrupted run: the plan from where the robot stands, lifting first, through
//! every waypoint after the last completed stroke.

use urdraw_kin::{Base, Pose, Tcp};

use crate::approach::LIFT_M;
use crate::plan::{PenSpan, Plan, Waypoint};

/// A plan that finishes an interrupted one (its pens: each pen change still ahead, and, for
/// a drawing of several pens resumed within one pen's strokes, a change to that pen at
/// `resume lift`).
#[derive(Clone, Debug)]
pub struct Resumed {
    /// `resume` (where the pen is), `resume lift` ([`LIFT_M`] above it), then the original
    /// plan's waypoints from [`Resumed::from_index`] on.
    pub plan: Plan,
    /// The last waypoint the interrupted run reached, by plan order (index into the original
    /// plan), if any.
    pub last_reached: Option<usize>,
    /// The original plan's waypoint the resumed plan continues with.
    pub from_index: usize,
}

/// Why there is nothing to resume.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ResumeError {
    /// Every stroke was completed already (what remains is pen-up travel).
    #[error("every stroke was finished already; nothing to resume")]
    NothingToResume,
}

/// The plan that finishes `plan` after an interrupted run reached the waypoints named
/// `reached` (in any order; names not in the plan are ignored), with the pen now at `here`.
/// It continues after the last completed stroke: a stroke is completed when its last point,
/// or the waypoint after it, was reached.
pub fn resume(
    plan: &Plan,
    reached: &[&str],
    here: &Pose<Base, Tcp>,
) -> Result<Resumed, ResumeError> {
    let waypoints = &plan.waypoints;
    let last_reached = reached
        .iter()
        .filter_map(|r| waypoints.iter().position(|w| w.name == *r))
        .max();
    // The end of the last completed stroke at or before it.
    let from_index = match last_reached {
        None => 0,
        Some(i) => (0..=i)
            .rev()
            .find(|&k| waypoints[k].on_board && waypoints.get(k + 1).is_none_or(|n| !n.on_board))
            .map_or(0, |k| k + 1),
    };
    if waypoints
        .get(from_index..)
        .is_none_or(|rest| rest.iter().all(|w| !w.on_board))
    {
        return Err(ResumeError::NothingToResume);
    }
    let mut resumed = vec![
        Waypoint {
            name: "resume".into(),
            base_from_tcp: *here,
            on_board: false,
        },
        Waypoint {
            name: "resume lift".into(),
            base_from_tcp: plan.lifted(here, LIFT_M),
            on_board: false,
        },
    ];
    resumed.extend(waypoints[from_index..].iter().cloned());
    // The pens from there on. A drawing of several pens resumed within one pen's strokes
    // first stops for that pen (whatever is in the holder now), once the pen is lifted.
    let shift = |i: usize| i + 2 - from_index;
    let mut pens: Vec<PenSpan> = Vec::new();
    if !plan.pens.iter().any(|p| p.from_waypoint == from_index)
        && let Some(current) = plan.pen_at(from_index)
    {
        pens.push(PenSpan {
            from_waypoint: 1,
            change: plan.pens.len() > 1,
            ..current.clone()
        });
    }
    pens.extend(
        plan.pens
            .iter()
            .filter(|p| p.from_waypoint >= from_index)
            .map(|p| PenSpan {
                from_waypoint: shift(p.from_waypoint),
                ..p.clone()
            }),
    );
    Ok(Resumed {
        plan: Plan {
            waypoints: resumed,
            board: plan.board,
            pens,
        },
        last_reached,
        from_index,
    })
}
