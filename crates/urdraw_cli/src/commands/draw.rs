//! `urdraw draw t | spline | image | svg | text`: plan, preflight, then drive the simulator
//! or a UR controller with IK, RR and/or JT, writing summary.json, run.jsonl and drawing.svg.

use std::fs;
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use urdraw_control::plan::Plan;
use urdraw_control::resume::{self, ResumeError};
use urdraw_control::session::{MethodRun, Session};
use urdraw_control::{DriveOptions, RunStatus};
use urdraw_kin::{DhModel, JointVector, fk};
use urdraw_record::{
    Fingerprint, LimitsRecord, MethodLog, PlanWaypoint, Preflight, RunEvent, RunLog, RunRecord,
    Setup, Summary, joints,
};
use urdraw_robot::RobotBackend;
use urdraw_robot::sim::{SimConfig, SimRobot};
use urdraw_ur_client::backend::{DhComparison, UrBackend, compare_dh};

use crate::args::{DrawArgs, DrawTask, RobotTarget, RunArgs, Source};
use crate::config::{RobotConfig, RunConfig, short};
use crate::error::TaskFailure;
use crate::jobs::{self, Job};
use crate::output::{self, Printed, RunSink};

/// `urdraw draw ...`; returns whether every run succeeded.
pub fn draw(args: DrawArgs) -> Result<bool> {
    let (source, run_args) = match args.task {
        DrawTask::T(t) => {
            let robot = RobotConfig::new(&t.run.robot)?;
            let run = RunConfig::new(&t.run, &robot)?;
            let job = jobs::t(&t, &robot, det_threshold(&run))?;
            return execute(&job, &robot, &run);
        }
        DrawTask::Spline { source, run } => (Source::Spline(source), run),
        DrawTask::Image { source, run } => (Source::Image(source), run),
        DrawTask::Svg { source, run } => (Source::Svg(source), run),
        DrawTask::Text { source, run } => (Source::Text(source), run),
    };
    draw_source(&source, &run_args)
}

fn draw_source(source: &Source, args: &RunArgs) -> Result<bool> {
    let robot = RobotConfig::new(&args.robot)?;
    let run = RunConfig::new(args, &robot)?;
    let job = jobs::source(source, &robot, det_threshold(&run))?;
    execute(&job, &robot, &run)
}

/// The singular threshold taught poses are chosen with (the first method's).
fn det_threshold(run: &RunConfig) -> f64 {
    run.methods
        .first()
        .map_or(1e-6, |o| o.controller.det_threshold)
}

/// Connects to the controller and compares its D-H table with the model's. Returns the
/// backend and, with `--use-controller-dh` and a difference, the controller's model to use.
fn connect_ur(
    host: std::net::IpAddr,
    run: &RunConfig,
    model: &DhModel,
) -> Result<(UrBackend, Option<DhModel>)> {
    let mut backend = UrBackend::connect_with(host, run.power_on, run.servo)
        .map_err(|e| TaskFailure(format!("ur://{host}: {e}")))?;
    backend.set_stream_timeout(run.stream_timeout);
    let (max_m, max_rad, controller) = match compare_dh(&backend.info, model)? {
        DhComparison::Same => return Ok((backend, None)),
        DhComparison::Differs {
            max_m,
            max_rad,
            controller,
        } => (max_m, max_rad, *controller),
    };
    if !run.use_controller_dh {
        return Err(TaskFailure(format!(
            "ur://{host}: the controller's D-H table differs from the {} model by {:.2} mm and {:.2e} rad: pass --use-controller-dh to use the controller's, or --model-file with yours",
            model.name(),
            max_m * 1e3,
            max_rad
        ))
        .into());
    }
    errln!(
        "urdraw: using the controller's D-H table ({:.2} mm, {:.2e} rad from the {} model)",
        max_m * 1e3,
        max_rad,
        model.name()
    );
    Ok((backend, Some(controller)))
}

/// Refuses to resume `dir` unless it planned what this invocation plans (`now`), before
/// anything connects to a robot: a resume continues by waypoint name, so another drawing, a
/// moved pose, another model or TCP would skip or redraw the wrong strokes.
fn check_resume(dir: &Path, now: &Fingerprint, out: Option<&Path>) -> Result<()> {
    let same = |a: &Path, b: &Path| match (fs::canonicalize(a), fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    if out.is_some_and(|out| same(out, dir)) {
        bail!(
            "--resume {}: --out is the same directory, which would overwrite the run being resumed: pass another --out",
            dir.display()
        );
    }
    let summary = urdraw_record::read_summary(dir).map_err(|e| anyhow!("--resume: {e}"))?;
    let Some(then) = summary.fingerprint else {
        bail!(
            "--resume: {} does not record what it planned (an older urdraw wrote it), so it cannot be checked to be the same drawing: nothing sent",
            dir.display()
        );
    };
    let differences = now.differences(&then);
    if !differences.is_empty() {
        bail!(
            "--resume: {} planned a different drawing ({}): nothing sent",
            dir.display(),
            differences.join("; ")
        );
    }
    Ok(())
}

/// The one method a resume continues, or the error naming the one to pass: checked before
/// anything connects to a robot.
fn resumed_method<'a>(dir: &Path, job: &Job, run: &'a RunConfig) -> Result<&'a DriveOptions> {
    let [o] = run.methods.as_slice() else {
        // Name the run that was interrupted: a robot that fails is not driven on by the next
        // method, so it is the one whose log does not reach the last waypoint.
        let last = job.plan.waypoints.last().map(|w| w.name.as_str());
        let interrupted = run.methods.iter().find(|o| {
            urdraw_record::progress(&urdraw_record::events_path(dir, o.method.name()))
                .is_ok_and(|p| !p.reached.iter().any(|n| Some(n.as_str()) == last))
        });
        match interrupted {
            Some(o) => bail!(
                "--resume continues one method at a time: in {} the {} run did not finish, so pass --method {}",
                dir.display(),
                o.method.name(),
                o.method.name()
            ),
            None => bail!("--resume continues one method at a time: pass --method ik, rr or jt"),
        }
    };
    Ok(o)
}

/// The plan that finishes the interrupted run in `dir` (one method's), from where the robot
/// stands, and the joints it starts from.
fn resume_plan(
    dir: &Path,
    job: &Job,
    run: &RunConfig,
    session_ctx: &urdraw_control::controller::StepContext<'_>,
    ur: Option<&mut UrBackend>,
) -> Result<(Plan, JointVector)> {
    let o = resumed_method(dir, job, run)?;
    let path = urdraw_record::events_path(dir, o.method.name());
    let progress = urdraw_record::progress(&path).map_err(|e| anyhow!("--resume: {e}"))?;
    let q_now = match ur {
        Some(backend) => backend
            .read_joints()
            .map_err(|e| anyhow!("--resume: {e}"))?,
        None => progress
            .last_state
            .map(JointVector::from)
            .ok_or_else(|| anyhow!("--resume: {} has no recorded state", path.display()))?,
    };
    let here = fk::base_from_tcp(session_ctx.model, session_ctx.tool0_from_tcp, &q_now);
    let reached: Vec<&str> = progress.reached.iter().map(String::as_str).collect();
    let resumed = resume::resume(&job.plan, &reached, &here).map_err(|e| match e {
        ResumeError::NothingToResume => anyhow!(
            "--resume: {} finished every stroke already; nothing to resume",
            path.display()
        ),
        other => anyhow!("--resume: {other}"),
    })?;
    let names = &job.plan.waypoints;
    errln!(
        "urdraw: resuming after {} from waypoint {}",
        resumed
            .last_reached
            .map_or("nothing", |i| names[i].name.as_str()),
        names[resumed.from_index].name
    );
    Ok((resumed.plan, q_now))
}

/// Removes what an earlier run left in `dir` (every method's run.jsonl and drawing.svg, the
/// report), before this run writes its summary there: a run directory describes one
/// invocation, so a log can never sit under the summary (and fingerprint) of another
/// drawing, which `--resume` would then trust.
fn clear_run_dir(dir: &Path) -> Result<()> {
    let remove = |path: &Path| match fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(anyhow!(
            "cannot remove {} of an earlier run: {e}",
            path.display()
        )),
        _ => Ok(()),
    };
    for method in ["ik", "rr", "jt"] {
        let sub = dir.join(method);
        remove(&sub.join("run.jsonl"))?;
        remove(&sub.join("drawing.svg"))?;
        // Only if empty: anything else there is the user's.
        let _ = fs::remove_dir(&sub);
    }
    remove(&dir.join("report.html"))
}

/// The run's events go to `DIR/METHOD/run.jsonl` with `--out`, and stay in memory (but the
/// commands) when a report is rendered without `--out`.
fn open_log(out: Option<&Path>, method: &str, keep: bool) -> Result<RunLog> {
    Ok(match out {
        Some(dir) => {
            let dir = dir.join(method);
            fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
            RunLog::create(&dir.join("run.jsonl"), keep)?
        }
        None if keep => RunLog::in_memory(),
        None => RunLog::discard(),
    })
}

/// Preflight, then every method (each on a fresh simulator, or one after the other on the
/// controller); writes the outputs; `Ok(false)` when a run failed.
pub fn execute(job: &Job, robot: &RobotConfig, run: &RunConfig) -> Result<bool> {
    // What is asked for, before the controller's D-H table can change the model.
    let fingerprint = Fingerprint::new(
        job.task,
        &robot.robot.model,
        &robot.robot.tool0_from_tcp,
        &job.plan,
    );
    if let Some(dir) = &run.resume {
        check_resume(dir, &fingerprint, run.out.as_deref())?;
        resumed_method(dir, job, run)?;
    }
    let (mut ur, controller_model) = match &run.target {
        RobotTarget::Sim => (None, None),
        RobotTarget::Ur(host) => {
            let (backend, model) = connect_ur(*host, run, &robot.robot.model)?;
            (Some(backend), model)
        }
    };
    // The model every method runs with, and the one the record says it ran with.
    let model = controller_model.as_ref().unwrap_or(&robot.robot.model);
    let tcp = &robot.robot.tool0_from_tcp;
    let ctx = urdraw_control::controller::StepContext {
        model,
        tool0_from_tcp: tcp,
        safety: &robot.safety,
    };
    let resumed = match &run.resume {
        None => None,
        Some(dir) => Some(resume_plan(dir, job, run, &ctx, ur.as_mut())?),
    };
    let (plan, q_start) = match &resumed {
        Some((p, q)) => (p, *q),
        None => (&job.plan, job.q_start),
    };
    let out = run.out.as_deref();
    if let Some(dir) = out {
        fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        clear_run_dir(dir)?;
    }
    let summary = |runs: Vec<RunRecord>, preflight: Preflight| Summary {
        drawing: job.drawing,
        fingerprint: Some(fingerprint.clone()),
        model: robot.robot.model.name().to_string(),
        plan: PlanWaypoint::all(plan),
        preflight,
        preset: run.preset.name().to_string(),
        robot: run.target.name(),
        runs,
        setup: Some(Setup {
            limits: run.methods.first().map(LimitsRecord::new),
            ..Setup::new(model, tcp, plan, robot.safety.config())
        }),
        spline: job.spline.clone(),
        start_joints: joints(&q_start),
        task: job.task.to_string(),
        tcp: robot.robot.tcp_name.clone(),
        waypoints: (job.task == "t").then(|| PlanWaypoint::all(plan)),
    };
    let session = Session {
        ctx: ctx.clone(),
        plan,
        q_start,
        methods: &run.methods,
    };
    // Preflight, once for the plan: if it fails nothing moves and every run.jsonl says why.
    let prepared = match session.preflight() {
        Ok(prepared) => prepared,
        Err(e) => {
            for o in &run.methods {
                let mut log = open_log(out, o.method.name(), false)?;
                log.record(RunEvent::Error {
                    t_secs: 0.0,
                    message: e.to_string(),
                });
                log.finish()?;
            }
            if let Some(dir) = out {
                urdraw_record::write_summary(dir, &summary(Vec::new(), Preflight::failed(&e)))?;
            }
            return Err(TaskFailure(e.to_string()).into());
        }
    };
    let preflight = prepared.report;
    // Per method: its estimated drawing time and a pause of --settle at every waypoint.
    let settle_secs = run
        .methods
        .iter()
        .map(|o| o.settle_secs)
        .fold(0.0, f64::max);
    let estimate_secs = preflight.duration_secs + settle_secs * plan.waypoints.len() as f64;
    if estimate_secs > run.max_duration_secs {
        return Err(TaskFailure(format!(
            "the drawing would take about {} s per method, over the limit of {} s: nothing moved (raise it with --max-duration-s)",
            short(estimate_secs),
            short(run.max_duration_secs)
        ))
        .into());
    }
    for w in &job.warnings {
        errln!("urdraw: warning: {w}");
    }
    if run.dry_run {
        if let Some(path) = &run.report_asked {
            errln!(
                "urdraw: note: --dry-run moves nothing, so there is no run to report: {} not written",
                path.display()
            );
        }
        let summary = summary(Vec::new(), Preflight::passed(&preflight));
        if let Some(dir) = out {
            urdraw_record::write_summary(dir, &summary)?;
        }
        if run.json {
            outln!("{}", urdraw_record::to_pretty_json(&summary))?;
        } else {
            let det_margin = run.methods.first().map_or(1e-4, |o| o.det_margin);
            outln!(
                "preflight ok: {} waypoints, {} targets checked (IK, safety along every move, |det J_b| >= {det_margin:.1e}, no branch change with the pen down); min |det J_b| {:.3e}; estimated drawing time {:.1} s",
                plan.waypoints.len(),
                preflight.targets,
                preflight.min_abs_det_jb,
                preflight.duration_secs
            )?;
        }
        return Ok(true);
    }
    // The summary before anything moves, so that a run killed midway still says what it
    // planned (and can be resumed); it is written again, with the runs, at the end.
    if let Some(dir) = out {
        urdraw_record::write_summary(dir, &summary(Vec::new(), Preflight::passed(&preflight)))?;
    }
    // --live: the page's server, for as long as the runs take.
    let live = match run.live {
        Some(addr) => Some(start_live(
            addr, job, &ctx, plan, &q_start, run, &preflight,
        )?),
        None => None,
    };
    // From here on SIGINT and SIGTERM stop the run as STOP does (the robot stopped, the
    // record and the report written, exit 1), also in a background job that ignores SIGINT.
    crate::signals::handle().context("cannot handle SIGINT and SIGTERM")?;
    let mut logs = Vec::new();
    let mut runs: Vec<MethodRun> = Vec::new();
    for o in &run.methods {
        if live.as_ref().is_some_and(|(hub, _)| hub.stop_requested()) {
            break; // STOP ends the invocation, not only the method it came in
        }
        if let Some(signal) = crate::signals::received() {
            errln!("urdraw: {signal}: the run stopped");
            break;
        }
        let name = o.method.name();
        // With --out the report streams the files afterwards; only a report without --out
        // needs the events kept in memory.
        let keep = run.report.is_some() && out.is_none();
        let log = open_log(out, name, keep)?;
        let live_sink = live
            .as_ref()
            .map(|(hub, _)| hub.sink(name, model, tcp, &plan.board));
        let mut sink = RunSink::new(log, run.progress, o.method, plan.waypoints.len(), live_sink);
        let method_run = match &mut ur {
            None => {
                let mut sim = simulator(robot, q_start, o, run.realtime)?;
                session.run(&prepared, &mut sim, o, &mut sink)
            }
            Some(backend) => session.run(&prepared, backend, o, &mut sink),
        }
        .map_err(|e| TaskFailure(e.to_string()))?;
        let events = sink.finish().finish()?;
        if keep {
            logs.push(MethodLog {
                method: name.to_string(),
                events,
            });
        }
        if let Some(dir) = out {
            let path = dir.join(name).join("drawing.svg");
            fs::write(&path, output::drawing_svg(plan, &method_run.ink))
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        let failed = method_run.report.status != RunStatus::Ok;
        runs.push(method_run);
        if failed && ur.is_some() {
            break; // a real robot that failed is not driven on by the next method
        }
    }
    if let Some((hub, _)) = &live {
        let failure = runs.iter().find_map(|r| match &r.report.status {
            RunStatus::Failed(f) => Some(f.to_string()),
            RunStatus::Ok => None,
        });
        match failure {
            None => hub.end("ok", "every method finished"),
            Some(m) if hub.stop_requested() => hub.end("stopped", &m),
            Some(m) => hub.end("failed", &m),
        }
    }
    let records = runs
        .iter()
        .map(|r| RunRecord::new(&r.report, r.ink.len()))
        .collect();
    let summary = summary(records, Preflight::passed(&preflight));
    if let Some(dir) = out {
        urdraw_record::write_summary(dir, &summary)?;
    }
    if let Some(path) = &run.report {
        let html = match out {
            // Streamed from the files just written: memory does not grow with the run.
            Some(dir) => urdraw_report::render_dir(dir)?,
            None => urdraw_report::render(&urdraw_record::Run {
                summary: summary.clone(),
                methods: logs,
            })?,
        };
        crate::files::write(path, html)?;
    }
    let printed: Vec<Printed<'_>> = runs
        .iter()
        .map(|r| Printed {
            report: &r.report,
            ink_strokes: r.ink.len(),
        })
        .collect();
    if run.json {
        outln!("{}", urdraw_record::to_pretty_json(&summary))?;
    } else {
        if job.strokes_on_board.is_some() {
            output::print_drawing_table(&printed, plan)?;
        } else {
            output::print_t_tables(&printed, plan)?;
        }
        output::print_totals(&printed)?;
    }
    let mut ok = true;
    for r in &runs {
        if let RunStatus::Failed(failure) = &r.report.status {
            ok = false;
            let m = failure.to_string();
            let method = r.report.method.name();
            if m.starts_with(method) {
                errln!("urdraw: error: {m}");
            } else {
                errln!("urdraw: error: {method}: {m}");
            }
        }
    }
    Ok(ok)
}

/// `--live`: the live view's hub and server for this plan, its address said on stderr.
fn start_live(
    addr: std::net::SocketAddr,
    job: &Job,
    ctx: &urdraw_control::controller::StepContext<'_>,
    plan: &Plan,
    q_start: &JointVector,
    run: &RunConfig,
    preflight: &urdraw_control::PreflightReport,
) -> Result<(
    std::sync::Arc<urdraw_live::Hub>,
    urdraw_live::http::LiveServer,
)> {
    let names: Vec<&str> = run.methods.iter().map(|o| o.method.name()).collect();
    let first = run
        .methods
        .first()
        .ok_or_else(|| anyhow!("no method to run"))?;
    let scene = urdraw_live::Scene::of_plan(
        job.task,
        ctx.model,
        ctx.safety.config(),
        plan,
        q_start,
        first,
        Some(preflight.duration_secs),
        &names,
    );
    let hub = urdraw_live::Hub::new(&scene);
    let server = urdraw_live::http::serve(addr, std::sync::Arc::clone(&hub))
        .map_err(|e| anyhow!("--live {addr}: cannot listen there: {e}"))?;
    errln!(
        "urdraw: live view on http://{}/ (its STOP is a convenience, not a safety function: the pendant's emergency stop is)",
        server.addr
    );
    Ok((hub, server))
}

/// A fresh simulator at `q_start` for one method's run.
fn simulator(
    robot: &RobotConfig,
    q_start: JointVector,
    options: &DriveOptions,
    realtime: bool,
) -> Result<SimRobot> {
    let config = SimConfig {
        speed_limit_rad_per_s: options.limits.joint_speed_rad_per_s,
        tick_secs: options.tick_secs,
        realtime,
        ..SimConfig::default()
    };
    Ok(SimRobot::new(
        robot.robot.model.clone(),
        robot.robot.tool0_from_tcp,
        q_start,
        config,
    )?)
}
