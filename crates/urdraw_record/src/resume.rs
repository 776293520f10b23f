//! Continuing an interrupted run from its directory (`urdraw draw … --resume DIR`): the
//! checks that it is the same drawing, the one method to continue, and the plan from where
//! the robot stands ([`urdraw_control::resume`]) — everything but reading the joints of a
//! real robot, which the caller does.

use std::path::{Path, PathBuf};

use urdraw_control::controller::{Method, StepContext};
use urdraw_control::resume::{self, ResumeError as PlanResumeError};
use urdraw_control::{DriveOptions, Plan};
use urdraw_kin::{JointVector, fk};

use crate::{Fingerprint, RecordError, events_path, progress, read_summary};

/// Why a run directory cannot be resumed. Nothing has been sent to a robot when one is
/// returned. The messages name the option (`--resume`), as the CLI shows them.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ResumeError {
    /// The new run would write into the directory it resumes.
    #[error(
        "--resume {}: --out is the same directory, which would overwrite the run being resumed: pass another --out",
        .0.display()
    )]
    SameDirectory(PathBuf),
    /// The record cannot be read.
    #[error("--resume: {0}")]
    Record(#[from] RecordError),
    /// The summary has no fingerprint (an older urdraw wrote it).
    #[error(
        "--resume: {} does not record what it planned (an older urdraw wrote it), so it cannot be checked to be the same drawing: nothing sent",
        .0.display()
    )]
    NoFingerprint(PathBuf),
    /// The directory planned another drawing.
    #[error("--resume: {} planned a different drawing ({}): nothing sent", .dir.display(), .differences.join("; "))]
    DifferentDrawing {
        /// The directory.
        dir: PathBuf,
        /// What differs, one phrase each.
        differences: Vec<String>,
    },
    /// Several methods were asked for; a resume continues one.
    #[error("--resume continues one method at a time: {}", match .interrupted {
        Some((dir, m)) => format!("in {} the {} run did not finish, so pass --method {}", dir.display(), m.name(), m.name()),
        None => "pass --method ik, rr or jt".to_string(),
    })]
    OneMethod {
        /// The directory and the method whose run did not finish, if one did not.
        interrupted: Option<(PathBuf, Method)>,
    },
    /// The log has no state to start from (and the robot's joints were not given).
    #[error("--resume: {} has no recorded state", .0.display())]
    NoState(PathBuf),
    /// Every stroke was drawn already.
    #[error("--resume: {} finished every stroke already; nothing to resume", .0.display())]
    NothingToResume(PathBuf),
    /// The plan cannot be continued.
    #[error("--resume: {0}")]
    Plan(PlanResumeError),
}

/// Refuses to resume `dir` unless it planned what is planned now (`now`), and unless the new
/// run writes elsewhere (`out`): a resume continues by waypoint name, so another drawing, a
/// moved pose, another model or TCP would skip or redraw the wrong strokes.
pub fn check_same_drawing(
    dir: &Path,
    now: &Fingerprint,
    out: Option<&Path>,
) -> Result<(), ResumeError> {
    let same = |a: &Path, b: &Path| match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    if out.is_some_and(|out| same(out, dir)) {
        return Err(ResumeError::SameDirectory(dir.to_path_buf()));
    }
    let summary = read_summary(dir)?;
    let Some(then) = summary.fingerprint else {
        return Err(ResumeError::NoFingerprint(dir.to_path_buf()));
    };
    let differences = now.differences(&then);
    if !differences.is_empty() {
        return Err(ResumeError::DifferentDrawing {
            dir: dir.to_path_buf(),
            differences,
        });
    }
    Ok(())
}

/// The one method of `methods` a resume of `dir` continues, or the error naming the one to
/// pass (the run that did not reach `plan`'s last waypoint: a robot that fails is not driven
/// on by the next method).
pub fn method_to_resume<'a>(
    dir: &Path,
    plan: &Plan,
    methods: &'a [DriveOptions],
) -> Result<&'a DriveOptions, ResumeError> {
    if let [o] = methods {
        return Ok(o);
    }
    let last = plan.waypoints.last().map(|w| w.name.as_str());
    let interrupted = methods.iter().find(|o| {
        progress(&events_path(dir, o.method.name()))
            .is_ok_and(|p| !p.reached.iter().any(|n| Some(n.as_str()) == last))
    });
    Err(ResumeError::OneMethod {
        interrupted: interrupted.map(|o| (dir.to_path_buf(), o.method)),
    })
}

/// The plan that finishes `method`'s interrupted run in `dir`.
#[derive(Clone, Debug)]
pub struct ResumePlan {
    /// From where the pen is, lifting first, through every waypoint after the last completed
    /// stroke.
    pub plan: Plan,
    /// The joints it starts from, rad.
    pub q_start: JointVector,
    /// The last waypoint the interrupted run reached, if any.
    pub after: Option<String>,
    /// The original plan's waypoint it continues with.
    pub from: String,
}

/// The plan that finishes `method`'s interrupted run of `plan` in `dir`, from `q_now` (the
/// robot's joints, rad) or, without them, the last recorded state.
pub fn resume_plan(
    dir: &Path,
    plan: &Plan,
    method: Method,
    ctx: &StepContext<'_>,
    q_now: Option<JointVector>,
) -> Result<ResumePlan, ResumeError> {
    let path = events_path(dir, method.name());
    let progress = progress(&path)?;
    let q_now = match q_now.or(progress.last_state.map(JointVector::from)) {
        Some(q) => q,
        None => return Err(ResumeError::NoState(path)),
    };
    let here = fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, &q_now);
    let reached: Vec<&str> = progress.reached.iter().map(String::as_str).collect();
    let resumed = resume::resume(plan, &reached, &here).map_err(|e| match e {
        PlanResumeError::NothingToResume => ResumeError::NothingToResume(path.clone()),
        other => ResumeError::Plan(other),
    })?;
    let name = |i: usize| plan.waypoints.get(i).map(|w| w.name.clone());
    Ok(ResumePlan {
        after: resumed.last_reached.and_then(name),
        from: name(resumed.from_index).unwrap_or_default(),
        plan: resumed.plan,
        q_start: q_now,
    })
}
