//! `urdraw draw t | spline | image | svg | text`: plan, preflight, then drive the simulator
//! or a UR controller with IK, RR and/or JT, writing summary.json, run.jsonl and drawing.svg.

use std::fs;
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use urdraw_control::RunStatus;
use urdraw_control::plan::Plan;
use urdraw_control::session::{MethodRun, Session};
use urdraw_kin::{DhModel, JointVector};
use urdraw_record::resume;
use urdraw_record::{
    Fingerprint, LimitsRecord, MethodLog, PlanWaypoint, Preflight, RunEvent, RunLog, RunRecord,
    Setup, Summary, joints,
};
use urdraw_robot::RobotBackend;
use urdraw_ur_client::backend::{DhComparison, UrBackend, compare_dh};

use crate::args::{DrawArgs, DrawTask, RobotTarget, RunArgs, Source};
use crate::config::{PenChangeWait, RobotConfig, RunConfig, short};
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
    let job = jobs::source(
        source,
        &robot,
        det_threshold(&run),
        run.world.contact.press_m,
    )?;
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
        remove(&urdraw_record::events_path(dir, method))?;
        remove(&urdraw_record::drawing_path(dir, method))?;
        // Only if empty: anything else there is the user's.
        let _ = fs::remove_dir(dir.join(method));
    }
    remove(&urdraw_record::report_path(dir))
}

/// The run's events go to `DIR/METHOD/run.jsonl` with `--out`, and stay in memory (but the
/// commands) when a report is rendered without `--out`.
fn open_log(out: Option<&Path>, method: &str, keep: bool) -> Result<RunLog> {
    Ok(match out {
        Some(dir) => {
            let path = urdraw_record::events_path(dir, method);
            if let Some(sub) = path.parent() {
                fs::create_dir_all(sub)
                    .with_context(|| format!("cannot create {}", sub.display()))?;
            }
            RunLog::create(&path, keep)?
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
        resume::check_same_drawing(dir, &fingerprint, run.out.as_deref())?;
        resume::method_to_resume(dir, &job.plan, &run.methods)?;
    }
    // A controller's pen changes wait for a hand: Enter on a terminal, or a set time (a
    // resumed drawing of several pens has a change too, if only the one it resumes with).
    let pens = job.plan.pens.len();
    if pens > 1 && !run.dry_run && matches!(run.target, RobotTarget::Ur(_)) {
        if run.methods.len() > 1 {
            bail!(
                "a drawing of {pens} pens is drawn by one method at a time on {} (each would start with the last pen in the holder): pass --method ik, rr or jt (nothing sent)",
                run.target.name()
            );
        }
        if run.pen_change == PenChangeWait::Enter {
            if !output::stdin_is_foreground_terminal() {
                bail!(
                    "a drawing of {pens} pens stops for each pen change on {}, and standard input is not a terminal this process can read (not one, or a background job's): pass --pen-change-wait-s S (nothing sent)",
                    run.target.name()
                );
            }
            output::read_enter_presses();
        }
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
        Some(dir) => {
            let o = resume::method_to_resume(dir, &job.plan, &run.methods)?;
            let q_now = match ur.as_mut() {
                Some(backend) => Some(
                    backend
                        .read_joints()
                        .map_err(|e| anyhow!("--resume: {e}"))?,
                ),
                None => None,
            };
            let r = resume::resume_plan(dir, &job.plan, o.method, &ctx, q_now)?;
            errln!(
                "urdraw: resuming after {} from waypoint {}",
                r.after.as_deref().unwrap_or("nothing"),
                r.from
            );
            Some(r)
        }
    };
    let (plan, q_start) = match &resumed {
        Some(r) => (&r.plan, r.q_start),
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
        pens: job.pens.clone(),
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
            for line in output::pen_lines(&job.pens) {
                outln!("{line}")?;
            }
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
    // --ros2: one node for every method's run; one that cannot start is a warning.
    if run.ros2.is_some() && ur.is_none() && !run.realtime {
        errln!(
            "urdraw: warning: --ros2 without --realtime: the simulator runs faster than real time, so the states reach the graph in a burst, stamped as they are sent"
        );
    }
    #[cfg(feature = "ros2")]
    let ros2 = run.ros2.as_ref().and_then(|settings| {
        // Where the robot stands: the controller's joints, or the simulator's start.
        let q_now = match &mut ur {
            Some(backend) => backend.read_joints().unwrap_or(q_start),
            None => q_start,
        };
        match crate::ros2::Ros2Out::start(settings, model, tcp, plan, &q_now) {
            Ok(out) => Some(std::sync::Arc::new(std::sync::Mutex::new(out))),
            Err(e) => {
                errln!("urdraw: warning: --ros2: {e}; drawing on without ROS 2");
                None
            }
        }
    });
    #[cfg(not(feature = "ros2"))]
    if run.ros2.is_some() {
        errln!(
            "urdraw: warning: --ros2: this urdraw was built without ROS 2 (its feature `ros2`); drawing on without it"
        );
    }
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
        let sink = RunSink::new(log, run.progress, o.method, plan.waypoints.len(), live_sink)
            .with_pen_change(run.pen_change, run.progress || ur.is_some());
        #[cfg(feature = "ros2")]
        let sink = sink.with_ros2(ros2.clone());
        let mut sink = sink;
        let method_run = match &mut ur {
            None => {
                let contact = run.world.contact(&plan.board);
                let mut sim = session.simulator(o, run.realtime, Some(contact))?;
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
            let path = urdraw_record::drawing_path(dir, name);
            fs::write(
                &path,
                output::drawing_svg(plan, &method_run.ink, &method_run.ink_pens),
            )
            .with_context(|| format!("cannot write {}", path.display()))?;
        }
        let failed = method_run.report.status != RunStatus::Ok;
        runs.push(method_run);
        if failed && ur.is_some() {
            break; // a real robot that failed is not driven on by the next method
        }
    }
    #[cfg(feature = "ros2")]
    if let Some(out) = &ros2 {
        let failed = out
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .failed();
        if failed > 0 {
            errln!("urdraw: warning: --ros2: {failed} messages could not be written");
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
