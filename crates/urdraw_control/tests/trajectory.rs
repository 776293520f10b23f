use urdraw_control::controller::StepContext;
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::task_t;
use urdraw_control::trajectory::{self, MotionLimits, PathOptions, Sampler};
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, JointVector, fk, ik};

#[test]
fn explore_t() {
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext { model: &model, tool0_from_tcp: &pen, safety: &safety };
    let q0 = task_t::default_start_joints();
    let start = fk::base_from_tcp(&model, &pen, &q0);
    let end = fk::base_from_tcp(&model, &pen, &task_t::default_end_joints());
    let plan = task_t::plan_t(&start, &end, 0.02).unwrap();
    let limits = MotionLimits::default();
    let t0 = std::time::Instant::now();
    let traj = trajectory::plan_trajectory(&ctx, &plan, &q0, &limits, &PathOptions { travel_grid_m: std::env::var("TG").map(|v| v.parse().unwrap()).unwrap_or(0.005), stroke_grid_m: std::env::var("SG").map(|v| v.parse().unwrap()).unwrap_or(0.001), ..PathOptions::default() }, 1e-4).unwrap();
    println!("planned in {:?}, grid {}", t0.elapsed(), traj.grid_points);
    let dt = 0.002;
    let mut q = q0;
    let mut qs: Vec<JointVector> = vec![q0];
    let mut ps = vec![start.translation()];
    for mv in &traj.moves {
        println!("{:?}: length {:.4} m, {:.3} s (optimal {:.3} s), waypoints {:?}", mv.kind, mv.path.length(), mv.profile.duration_secs(), mv.time_optimal_secs, mv.waypoints);
        let mut sampler = Sampler::new(mv);
        let n = (mv.profile.duration_secs() / dt).ceil() as usize;
        for k in 1..=n {
            let r = sampler.at(k as f64 * dt);
            let sols = ik::ik_tcp(&model, &pen, &r.pose, &q);
            let (qn, _) = ik::select_nearest(&sols, &q, model.limits(), |_| true).unwrap();
            q = qn;
            qs.push(q);
            ps.push(r.pose.translation());
        }
    }
    {
        let mv = &traj.moves[1];
        let (s, v, tt) = mv.profile.arrays();
        for k in 0..s.len() { if false { println!("grid {k}: s {:.4} v {:.4} t {:.4}", s[k], v[k], tt[k]); } }
    }
    let (mut vj, mut aj, mut vp, mut ap) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for k in 1..qs.len() - 1 {
        let a = ((qs[k + 1] - qs[k] * 2.0 + qs[k - 1]) / (dt * dt)).amax();
        if a > 1.4 { println!("tick {k}: accel {a:.3} {:?}", ((qs[k + 1] - qs[k] * 2.0 + qs[k - 1]) / (dt * dt)).as_slice()); }
    }
    for k in 1..qs.len() {
        vj = vj.max(((qs[k] - qs[k - 1]) / dt).amax());
        vp = vp.max((ps[k] - ps[k - 1]).norm() / dt);
        if k + 1 < qs.len() {
            aj = aj.max(((qs[k + 1] - qs[k] * 2.0 + qs[k - 1]) / (dt * dt)).amax());
            ap = ap.max((ps[k + 1] - ps[k] * 2.0 + ps[k - 1]).norm() / (dt * dt));
        }
    }
    println!("ticks {} max joint speed {vj:.4} accel {aj:.4} pen speed {vp:.4} accel {ap:.4}", qs.len());
}

#[test]
fn explore_rr() {
    use urdraw_control::driver::{DriveOptions, Event, EventSink};
    use urdraw_control::controller::Method;
    use urdraw_robot::sim::{SimConfig, SimRobot};
    struct S(Vec<(f64, f64, String)>);
    impl EventSink for S { fn event(&mut self, e: &Event<'_>) { if let Event::Iteration { t_secs, err, waypoint } = e { self.0.push((*t_secs, err.v_m, waypoint.to_string())); } } }
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext { model: &model, tool0_from_tcp: &pen, safety: &safety };
    let q0 = task_t::default_start_joints();
    let start = fk::base_from_tcp(&model, &pen, &q0);
    let end = fk::base_from_tcp(&model, &pen, &task_t::default_end_joints());
    let plan = task_t::plan_t(&start, &end, 0.02).unwrap();
    let mut robot = SimRobot::new(model.clone(), pen, q0, SimConfig::default()).unwrap();
    let mut sink = S(vec![]);
    let _ = urdraw_control::driver::run(&mut robot, &ctx, &plan, &DriveOptions::new(Method::Rr), &mut sink);
    for (t, v, w) in sink.0.iter().filter(|e| (1.455..1.475).contains(&e.0) || (1.375..1.39).contains(&e.0)) { println!("{t:.3} {v:.3e} {w}"); }
}

#[test]
fn explore_dot() {
    use urdraw_control::plan::{self, Placement};
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext { model: &model, tool0_from_tcp: &pen, safety: &safety };
    let q0 = task_t::default_start_joints();
    let at = |q: &JointVector| fk::base_from_tcp(&model, &pen, q).translation();
    let board = plan::board_from_points(&at(&q0), &at(&task_t::default_end_joints()), None).unwrap();
    let placement = Placement { board, pen_rotation: plan::pen_down_rotation(&board), pen_up_m: 0.05 };
    let stroke = vec![[0.071163, 0.065091], [0.070801, 0.064456], [0.071073, 0.064094], [0.071526, 0.064094], [0.071798, 0.064819], [0.071163, 0.065091]];
    let qs = JointVector::from([2.7967456898625174,-1.1134221825316815,1.6963429997938737,0.9878755095327041,1.5707963267948966,-0.2051335492768444]);
    let start = fk::base_from_tcp(&model, &pen, &qs);
    let p = plan::from_strokes(&placement, &[stroke], &start);
    let traj = trajectory::plan_trajectory(&ctx, &p, &qs, &MotionLimits::default(), &PathOptions::default(), 1e-4).unwrap();
    let dt = 0.002;
    let mut q = qs;
    let mut hist: Vec<JointVector> = vec![qs];
    for (m, mv) in traj.moves.iter().enumerate() {
        let (s, v, t) = mv.profile.arrays();
        println!("move {m} {:?} len {:.6} dur {:.4} grid {}", mv.kind, mv.path.length(), mv.profile.duration_secs(), s.len());
        if m == 1 { for k in 0..s.len() { println!("  {k}: s {:.7} v {:.5} t {:.5}", s[k], v[k], t[k]); } }
        let mut sampler = Sampler::new(mv);
        let n = (mv.profile.duration_secs() / dt).round() as usize;
        for k in 1..=n {
            let r = sampler.at(k as f64 * dt);
            let sols = ik::ik_tcp(&model, &pen, &r.pose, &q);
            q = ik::select_nearest(&sols, &q, model.limits(), |_| true).unwrap().0;
            hist.push(q);
            let l = hist.len();
            if l >= 3 {
                let a = ((hist[l-1] - hist[l-2]*2.0 + hist[l-3]) / (dt*dt)).amax();
                if a > 1.5 { println!("  move {m} tick {k} t {:.4} accel {a:.2}", k as f64 * dt); }
            }
        }
    }
}

#[test]
fn explore_travel() {
    use urdraw_control::plan::{self, Placement};
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext { model: &model, tool0_from_tcp: &pen, safety: &safety };
    let q0 = task_t::default_start_joints();
    let at = |q: &JointVector| fk::base_from_tcp(&model, &pen, q).translation();
    let board = plan::board_from_points(&at(&q0), &at(&task_t::default_end_joints()), None).unwrap();
    let placement = Placement { board, pen_rotation: plan::pen_down_rotation(&board), pen_up_m: 0.05 };
    let stroke = vec![[0.005, 0.004], [0.006, 0.004]];
    let above = placement.pose_at([0.0, 0.0], 0.05);
    let sols = ik::ik_tcp(&model, &pen, &above, &q0);
    let (qs, _) = ik::select_nearest(&sols, &q0, model.limits(), |_| true).unwrap();
    let start = fk::base_from_tcp(&model, &pen, &qs);
    let p = plan::from_strokes(&placement, &[stroke], &start);
    let traj = trajectory::plan_trajectory(&ctx, &p, &qs, &MotionLimits::default(), &PathOptions::default(), 1e-4).unwrap();
    let mv = &traj.moves[0];
    let (gs, gv, gt) = mv.profile.arrays();
    println!("travel len {:.5} dur {:.4}", mv.path.length(), mv.profile.duration_secs());
    for k in 0..gs.len() { println!("  grid {k}: s {:.6} v {:.5} t {:.5}", gs[k], gv[k], gt[k]); }
    // Fine: q(s) every 5 µm of path by IK; accel from (q', q'') and the profile's x(s), u(s).
    let h = 5e-6;
    let n = (mv.path.length() / h) as usize;
    let mut q = qs;
    let mut qq = Vec::new();
    for i in 0..=n { let pose = mv.path.at(i as f64 * h).pose; let sols = ik::ik_tcp(&model, &pen, &pose, &q); q = ik::select_nearest(&sols, &q, model.limits(), |_| true).unwrap().0; qq.push(q); }
    // time-sample the profile finely to map s -> (v, u)
    let mut worst = (0.0, 0.0);
    let dur = mv.profile.duration_secs();
    let m = 20000;
    for i in 1..m { let t = dur * i as f64 / m as f64; let (s, v, u) = mv.profile.sample(t); let k = ((s / h) as usize).clamp(1, n - 1);
        let d1 = (qq[k+1] - qq[k-1]) / (2.0*h); let d2 = (qq[k+1] - qq[k]*2.0 + qq[k-1]) / (h*h);
        let a = (d1 * u + d2 * v * v).amax(); if a > worst.0 { worst = (a, s); } }
    println!("worst fine accel {:.4} at s {:.6}", worst.0, worst.1);
}

#[test]
fn explore_dot_scan() {
    use urdraw_control::plan::{self, Placement};
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext { model: &model, tool0_from_tcp: &pen, safety: &safety };
    let q0 = task_t::default_start_joints();
    let at = |q: &JointVector| fk::base_from_tcp(&model, &pen, q).translation();
    let board = plan::board_from_points(&at(&q0), &at(&task_t::default_end_joints()), None).unwrap();
    let placement = Placement { board, pen_rotation: plan::pen_down_rotation(&board), pen_up_m: 0.05 };
    let base = vec![[0.071163, 0.053127], [0.071798, 0.052855], [0.071526, 0.052130], [0.071073, 0.052130], [0.070801, 0.052492], [0.071163, 0.053127]];
    let mut worst = (0.0, 0, 0);
    for ix in 0..20 { for iy in 0..20 {
        let stroke: Vec<[f64; 2]> = base.iter().map(|p| [p[0] - 0.06 + ix as f64 * 0.005, p[1] - 0.05 + iy as f64 * 0.005]).collect();
        let above = placement.pose_at(stroke[0], 0.05);
        let sols = ik::ik_tcp(&model, &pen, &above, &q0);
        let Some((qs, _)) = ik::select_nearest(&sols, &q0, model.limits(), |_| true) else { continue };
        let start = fk::base_from_tcp(&model, &pen, &qs);
        let p = plan::from_strokes(&placement, &[stroke], &start);
        let Ok(traj) = trajectory::plan_trajectory(&ctx, &p, &qs, &MotionLimits::default(), &PathOptions::default(), 1e-4) else { continue };
        let dt = 0.002;
        let mut q = qs;
        let mut hist: Vec<JointVector> = vec![qs, qs];
        for mv in traj.moves.iter() {
            let mut sampler = Sampler::new(mv);
            let n = (mv.profile.duration_secs() / dt).round() as usize;
            for k in 1..=n {
                let r = sampler.at(k as f64 * dt);
                let sols = ik::ik_tcp(&model, &pen, &r.pose, &q);
                q = ik::select_nearest(&sols, &q, model.limits(), |_| true).unwrap().0;
                hist.push(q);
                let l = hist.len();
                let a = ((hist[l-1] - hist[l-2]*2.0 + hist[l-3]) / (dt*dt)).amax();
                if a > worst.0 { worst = (a, ix, iy); }
            }
        }
    }}
    println!("worst {worst:?}");
}
