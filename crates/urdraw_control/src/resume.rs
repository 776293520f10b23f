//! Finishing an interrupted run: the plan from where the robot stands, lifting first, through
//! every waypoint after the last completed stroke.

use urdraw_kin::{Base, Pose, Tcp};

use crate::approach::LIFT_M;
use crate::plan::{Plan, Waypoint};

/// A plan that finishes an interrupted one.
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
    Ok(Resumed {
        plan: Plan {
            waypoints: resumed,
            board: plan.board,
        },
        last_reached,
        from_index,
    })
}
