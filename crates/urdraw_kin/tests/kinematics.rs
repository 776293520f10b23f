use nalgebra::{Matrix4, Rotation3};
use rand::{Rng, SeedableRng, rngs::SmallRng};
use urdraw_kin::fk::{self, dh_matrix};
use urdraw_kin::ik::{self, Elbow, Shoulder, Wrist};
use urdraw_kin::jacobian::{self, fk_with_body_jacobian};
use urdraw_kin::math::{TAU, wrap_to_pi};
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::se3::{self, Twist};
use urdraw_kin::{Base, DhModel, JointLimits, JointVector, Pose, Structure, Tcp, Tool0, UrModel};

const PI: f64 = std::f64::consts::PI;

fn random_q(rng: &mut SmallRng) -> JointVector {
    JointVector::from_fn(|_, _| rng.random_range(-TAU..TAU))
}

pub(crate) fn random_tcp(rng: &mut SmallRng) -> Pose<Tool0, Tcp> {
    Pose::from_parts(
        urdraw_kin::Vec3::new(
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(0.0..0.2),
        ),
        Rotation3::from_euler_angles(
            rng.random_range(-PI..PI),
            rng.random_range(-1.5..1.5),
            rng.random_range(-PI..PI),
        ),
    )
}

pub(crate) fn all_models() -> Vec<DhModel> {
    UrModel::ALL.iter().map(|&m| DhModel::ur(m)).collect()
}

/// A UR5 with calibration-sized deltas on every D-H entry: the general code paths.
pub(crate) fn calibrated_ur5() -> DhModel {
    let ur5 = DhModel::ur5();
    let mut a = *ur5.a_m();
    let mut d = *ur5.d_m();
    let mut alpha = *ur5.alpha_rad();
    let da = [0.0002, -0.0011, 0.0007, 0.0003, -0.0002, 0.0001];
    let dd = [0.0004, 0.0, 0.0, -0.0006, 0.0009, -0.0003];
    let dalpha = [0.0005, -0.0003, 0.0008, -0.0002, 0.0004, 0.0];
    for i in 0..6 {
        a[i] += da[i];
        d[i] += dd[i];
        alpha[i] += dalpha[i];
    }
    let theta = [0.001, -0.002, 0.0015, -0.0005, 0.0007, 0.0];
    DhModel::new("ur5-calibrated", a, d, alpha, theta, *ur5.limits()).unwrap()
}

fn dh_product(model: &DhModel, q: &JointVector) -> Matrix4<f64> {
    (0..6).fold(Matrix4::identity(), |t, i| {
        t * dh_matrix(
            q[i] + model.theta_offset_rad()[i],
            model.d_m()[i],
            model.a_m()[i],
            model.alpha_rad()[i],
        )
    })
}

/// Largest of the position error (m) and rotation error angle (rad) between two poses.
fn pose_distance<A, B>(x: &Pose<A, B>, y: &Pose<A, B>) -> f64 {
    let dp = (x.translation() - y.translation()).norm();
    let dr = se3::rotation_log(&(x.rotation().inverse() * y.rotation())).norm();
    dp.max(dr)
}

#[test]
fn fk_matches_plain_product_of_dh_matrices() {
    let mut rng = SmallRng::seed_from_u64(1234);
    let mut models = all_models();
    models.push(calibrated_ur5());
    for model in &models {
        for _ in 0..2000 {
            let q = random_q(&mut rng);
            let expected = dh_product(model, &q);
            let got = fk::base_from_tool0(model, &q).to_matrix();
            assert!(
                (got - expected).norm() < 1e-14,
                "{}: FK differs from the D-H product by {:e} at q = {q:?}",
                model.name(),
                (got - expected).norm()
            );
            // Joint origins are the partial products' translations.
            let origins = fk::joint_origins(model, &q);
            let mut t = Matrix4::identity();
            for (i, origin) in origins.iter().enumerate() {
                t *= dh_matrix(
                    q[i] + model.theta_offset_rad()[i],
                    model.d_m()[i],
                    model.a_m()[i],
                    model.alpha_rad()[i],
                );
                let o = t.fixed_view::<3, 1>(0, 3).into_owned();
                assert!(
                    (origin.coords - o).norm() < 1e-14,
                    "{} origin {i}",
                    model.name()
                );
            }
        }
    }
}

#[test]
fn fk_matches_product_of_exponentials() {
    // An independent algorithm: g(q) = exp(ξ1 q1) ⋯ exp(ξ6 q6) g(0), with the screw axes
    // ξ_i = [−z_i × o_i; z_i] read off the zero configuration.
    let mut rng = SmallRng::seed_from_u64(99);
    for model in all_models() {
        let zero = fk::chain(&model, &JointVector::zeros());
        let g0 = fk::base_from_tool0(&model, &JointVector::zeros());
        for _ in 0..300 {
            let q = random_q(&mut rng);
            let mut g = nalgebra::IsometryMatrix3::identity();
            for i in 0..6 {
                let w = zero.z[i];
                let v = -w.cross(&zero.origin_m[i]);
                g *= se3::exp(&Twist::new(v * q[i], w * q[i]));
            }
            let poe: Pose<Base, Tool0> = Pose::from_isometry(g * g0.isometry());
            let dh = fk::base_from_tool0(&model, &q);
            assert!(
                pose_distance(&poe, &dh) < 1e-13,
                "{} at {q:?}",
                model.name()
            );
        }
    }
}

#[test]
fn jacobians_match_finite_differences_and_each_other() {
    let mut rng = SmallRng::seed_from_u64(7);
    let h = 1e-6;
    let mut models = all_models();
    models.push(calibrated_ur5());
    for model in &models {
        for _ in 0..200 {
            let q = random_q(&mut rng);
            let tcp = random_tcp(&mut rng);
            let (g, jb) = fk_with_body_jacobian(model, &tcp, &q);
            let js = jacobian::spatial_jacobian(model, &q);
            for i in 0..6 {
                let mut qp = q;
                qp[i] += h;
                let mut qm = q;
                qm[i] -= h;
                let gp = fk::base_from_tcp(model, &tcp, &qp);
                let gm = fk::base_from_tcp(model, &tcp, &qm);
                // body: g⁻¹ ġ ; spatial: ġ g⁻¹
                let body = (se3::log(&(g.isometry().inverse() * gp.isometry())).to_vector()
                    - se3::log(&(g.isometry().inverse() * gm.isometry())).to_vector())
                    / (2.0 * h);
                let spatial = (se3::log(&(gp.isometry() * g.isometry().inverse())).to_vector()
                    - se3::log(&(gm.isometry() * g.isometry().inverse())).to_vector())
                    / (2.0 * h);
                assert!(
                    (jb.0.column(i) - body).norm() < 1e-8,
                    "{}: J_b column {i} off by {:e}",
                    model.name(),
                    (jb.0.column(i) - body).norm()
                );
                assert!(
                    (js.0.column(i) - spatial).norm() < 1e-8,
                    "{}: J_s column {i} off by {:e}",
                    model.name(),
                    (js.0.column(i) - spatial).norm()
                );
            }
            // J_b = Ad(g⁻¹) J_s, and back.
            assert!((js.to_body(&g).0 - jb.0).norm() < 1e-13, "{}", model.name());
            assert!(
                (jb.to_spatial(&g).0 - js.0).norm() < 1e-13,
                "{}",
                model.name()
            );
            // det is the same for J_b, J_s and every TCP.
            let det_tool0 = jacobian::body_jacobian(model, &Pose::identity(), &q).det();
            assert!((jb.det() - js.det()).abs() < 1e-13);
            assert!((jb.det() - det_tool0).abs() < 1e-13);
            // Yoshikawa's definition, sqrt(det(J Jᵀ)), which |det J| equals for a square J.
            let yoshikawa = (jb.0 * jb.0.transpose()).determinant().max(0.0).sqrt();
            assert!(
                (jb.manipulability() - yoshikawa).abs() <= 1e-9 * yoshikawa.max(1e-3),
                "{}: manipulability {} vs {yoshikawa}",
                model.name(),
                jb.manipulability()
            );
        }
    }
}

#[test]
fn det_jb_matches_the_closed_form() {
    let mut rng = SmallRng::seed_from_u64(11);
    for model in all_models() {
        for _ in 0..2000 {
            let q = random_q(&mut rng);
            let numeric = jacobian::body_jacobian(&model, &Pose::identity(), &q).det();
            let closed = jacobian::det_body_jacobian(&model, &q);
            assert!(
                (numeric - closed).abs() < 1e-13,
                "{}: det J_b = {numeric}, closed form {closed}",
                model.name()
            );
        }
    }
}

fn check_ik_reproduces(model: &DhModel, q: &JointVector, tcp: &Pose<Tool0, Tcp>, what: &str) {
    check_ik_reproduces_within(model, q, tcp, what, 1e-12);
}

fn check_ik_reproduces_within(
    model: &DhModel,
    q: &JointVector,
    tcp: &Pose<Tool0, Tcp>,
    what: &str,
    tolerance: f64,
) {
    let goal = fk::base_from_tcp(model, tcp, q);
    let solutions = ik::ik_tcp(model, tcp, &goal, q);
    assert!(
        !solutions.is_empty(),
        "{}: {what}: no solution at {q:?}",
        model.name()
    );
    for s in &solutions {
        assert!(
            s.q.iter().all(|v| v.is_finite()),
            "{what}: NaN in {:?}",
            s.q
        );
        let back = fk::base_from_tcp(model, tcp, &s.q);
        let err = pose_distance(&back, &goal);
        assert!(
            err <= tolerance,
            "{}: {what}: branch {} misses the pose by {err:e} at q = {q:?}",
            model.name(),
            s.branch
        );
    }
}

fn contains_mod_2pi(solutions: &ik::IkSolutions, q: &JointVector, tol: f64) -> bool {
    solutions
        .iter()
        .any(|s| (0..6).all(|i| wrap_to_pi(s.q[i] - q[i]).abs() < tol))
}

#[test]
fn ik_returns_every_branch_and_each_reproduces_the_pose() {
    let mut rng = SmallRng::seed_from_u64(1234);
    for model in all_models() {
        let mut eight = 0;
        for _ in 0..3000 {
            let q = random_q(&mut rng);
            let tcp = random_tcp(&mut rng);
            check_ik_reproduces(&model, &q, &tcp, "random");
            let goal = fk::base_from_tcp(&model, &tcp, &q);
            let solutions = ik::ik_tcp(&model, &tcp, &goal, &q);
            // Away from singularities the set contains q itself, with q's branch.
            let det = jacobian::det_body_jacobian(&model, &q);
            if det.abs() > 1e-4 {
                assert!(
                    contains_mod_2pi(&solutions, &q, 1e-9),
                    "{}: q = {q:?} not among {:?}",
                    model.name(),
                    solutions.as_slice()
                );
                let own = ik::branch_of(&model, &q);
                assert!(
                    solutions.iter().any(|s| s.branch == own
                        && (0..6).all(|i| wrap_to_pi(s.q[i] - q[i]).abs() < 1e-9))
                );
            }
            // Every solution's label is the branch its joints are in; labels are distinct.
            for (k, s) in solutions.iter().enumerate() {
                assert_eq!(ik::branch_of(&model, &s.q), s.branch, "{}", model.name());
                for t in &solutions.as_slice()[k + 1..] {
                    assert_ne!(s.branch, t.branch, "{}: duplicate label", model.name());
                }
            }
            eight += usize::from(solutions.len() == 8);
        }
        assert!(
            eight > 1000,
            "{}: only {eight} of 3000 poses gave 8 branches",
            model.name()
        );
    }
}

#[test]
fn ik_of_calibrated_model_refines_to_exact_solutions() {
    let mut rng = SmallRng::seed_from_u64(5);
    let model = calibrated_ur5();
    assert_eq!(model.structure(), Structure::General);
    let mut found_self = 0;
    let n = 500;
    for _ in 0..n {
        let q = random_q(&mut rng);
        check_ik_reproduces(&model, &q, &tool0_from_pen(), "calibrated");
        let goal = fk::base_from_tcp(&model, &tool0_from_pen(), &q);
        let solutions = ik::ik_tcp(&model, &tool0_from_pen(), &goal, &q);
        if jacobian::det_body_jacobian(&model, &q).abs() > 1e-3 {
            found_self += usize::from(contains_mod_2pi(&solutions, &q, 1e-9));
        } else {
            found_self += 1;
        }
    }
    assert!(
        found_self >= n * 99 / 100,
        "q itself found for only {found_self} of {n}"
    );
}

#[test]
fn ik_at_singular_configurations_reproduces_the_pose() {
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let (l1, l2, l4) = (0.425_f64, 0.39225_f64, 0.09465_f64);
    // Wrist centre on the base axis in the SPEC's sense: L1 c2 + L2 c23 − L4 s234 = 0.
    let (t2, t3) = (-PI / 2.0, 0.1_f64);
    let t234 = ((l1 * t2.cos() + l2 * (t2 + t3).cos()) / l4).asin();
    let shoulder = JointVector::from([0.4, t2, t3, t234 - t2 - t3, 0.8, -0.3]);
    assert!(jacobian::det_body_jacobian(&model, &shoulder).abs() < 1e-15);
    // At the wrist singularity manipulability is 0 up to rounding, not sqrt(rounding).
    let wrist = JointVector::from([0.3, -1.0, 1.2, -0.5, 0.0, 0.4]);
    let m = jacobian::body_jacobian(&model, &Pose::identity(), &wrist).manipulability();
    assert!(m < 1e-15, "manipulability {m} at q5 = 0");
    let cases = [
        (
            "elbow theta3 = 0",
            JointVector::from([0.3, -1.0, 0.0, -0.5, 1.2, 0.4]),
        ),
        (
            "elbow theta3 = pi",
            JointVector::from([0.3, -1.0, PI, -0.5, 1.2, 0.4]),
        ),
        (
            "wrist theta5 = 0",
            JointVector::from([0.3, -1.0, 1.2, -0.5, 0.0, 0.4]),
        ),
        (
            "wrist theta5 = pi",
            JointVector::from([0.3, -1.0, 1.2, -0.5, PI, 0.4]),
        ),
        ("shoulder", shoulder),
        (
            "home",
            JointVector::from([0.0, -PI / 2.0, 0.0, -PI / 2.0, 0.0, 0.0]),
        ),
        ("zero", JointVector::zeros()),
    ];
    for (what, q) in cases {
        for tcp in [Pose::identity(), pen] {
            check_ik_reproduces(&model, &q, &tcp, what);
        }
        let goal = fk::base_from_tool0(&model, &q);
        let solutions = ik::ik_tool0(&model, &goal, &q);
        assert!(
            contains_mod_2pi(&solutions, &q, 1e-6),
            "{what}: q not among solutions"
        );
    }
    // The home pose as a user types it (1.5708 for π/2: the arm 7e-6 rad off straight up) is
    // singular at the shoulder, elbow and wrist at once, and fully stretched: its IK must
    // still hold the joints it came from, on every model.
    for name in ["ur3e", "ur5", "ur10e", "ur30"] {
        let model = DhModel::ur(name.parse::<urdraw_kin::model::UrModel>().unwrap());
        for q1 in [0.0, 0.3] {
            let q = JointVector::from([q1, -1.5708, 0.0, -1.5708, 0.0, 0.0]);
            let goal = fk::base_from_tool0(&model, &q);
            let solutions = ik::ik_tool0(&model, &goal, &q);
            assert!(
                contains_mod_2pi(&solutions, &q, 1e-6),
                "{name}, q1 = {q1}: typed home not among {} solutions",
                solutions.len()
            );
            // Every branch found reproduces it, to the stretched arm's 1e-10 slack.
            check_ik_reproduces_within(&model, &q, &Pose::identity(), name, 1e-10);
        }
    }
    // At the wrist singularity θ6 follows the hint and the pose is still reproduced.
    let q = JointVector::from([0.3, -1.0, 1.2, -0.5, 0.0, 0.4]);
    let goal = fk::base_from_tool0(&model, &q);
    let mut hint = q;
    hint[5] = 2.0;
    let solutions = ik::ik_tool0(&model, &goal, &hint);
    let singular: Vec<_> = solutions
        .iter()
        .filter(|s| s.q[4].sin().abs() < 1e-9)
        .collect();
    assert!(!singular.is_empty());
    assert!(
        singular.iter().all(|s| (s.q[5] - 2.0).abs() < 1e-15),
        "{singular:?}"
    );
    for s in &solutions {
        assert!(pose_distance(&fk::base_from_tool0(&model, &s.q), &goal) < 1e-12);
    }
}

#[test]
fn unreachable_poses_give_an_empty_set_not_nan() {
    let model = DhModel::ur5();
    for p in [
        [2.0, 0.0, 0.3],
        [0.0, 0.0, 1.5],
        [0.01, 0.0, 0.2],
        [1e6, 0.0, 0.0],
    ] {
        let goal: Pose<Base, Tool0> =
            Pose::from_parts(urdraw_kin::Vec3::from(p), Rotation3::identity());
        let solutions = ik::ik_tool0(&model, &goal, &JointVector::zeros());
        assert!(
            solutions.is_empty(),
            "{p:?} gave {:?}",
            solutions.as_slice()
        );
    }
    let nan: Pose<Base, Tool0> = Pose::from_parts(
        urdraw_kin::Vec3::new(f64::NAN, 0.0, 0.0),
        Rotation3::identity(),
    );
    assert!(ik::ik_tool0(&model, &nan, &JointVector::zeros()).is_empty());
}

#[test]
fn selection_picks_nearest_2pi_representation_within_limits() {
    let model = DhModel::ur5();
    let q = JointVector::from([2.7498, -1.0955, 1.6680, 0.9983, 1.5708, -1.9626]);
    let goal = fk::base_from_tcp(&model, &tool0_from_pen(), &q);
    let solutions = ik::ik_tcp(&model, &tool0_from_pen(), &goal, &q);
    // Current joints shifted by 2π on joint 1: the selection follows them there.
    let mut current = q;
    current[0] -= TAU;
    let (selected, branch) =
        ik::select_nearest(&solutions, &current, model.limits(), |_| true).unwrap();
    assert!((selected - current).norm() < 1e-9, "{selected:?}");
    assert_eq!(branch, ik::branch_of(&model, &q));
    assert_eq!(
        (branch.shoulder, branch.elbow, branch.wrist),
        (Shoulder::Left, Elbow::Up, Wrist::Up)
    );
    // Tight limits exclude the representation: joint 1 limited to [-1, 1] has no 2.75 rad.
    let mut limits = *model.limits();
    limits.position_min_rad[0] = -1.0;
    limits.position_max_rad[0] = 1.0;
    assert!(ik::nearest_representation(&q, &q, &limits).is_none());
    // The filter is honoured: rejecting the nearest gives another branch.
    let (other, other_branch) =
        ik::select_nearest(&solutions, &q, model.limits(), |c| (c - q).norm() > 1e-6).unwrap();
    assert!((other - q).norm() > 1e-6);
    assert_ne!(other_branch, branch);
    // Representations stay within ±2π limits.
    let limits = JointLimits::ur([PI; 6]);
    let near_limit = JointVector::from([6.2, -6.2, 3.0, 0.0, 0.0, 0.0]);
    let r = ik::nearest_representation(
        &JointVector::from([-0.2, 0.2, 3.0, 0.0, 0.0, 0.0]),
        &near_limit,
        &limits,
    )
    .unwrap();
    assert!((r[0] - (TAU - 0.2)).abs() < 1e-12 && (r[1] - (-TAU + 0.2)).abs() < 1e-12);
}

#[test]
fn default_t_poses_are_pen_down_at_five_centimetres() {
    // The taught joints of the default T task (issue 3): the pen points straight down at
    // 0.05 m in base, and the bar is 10 cm long.
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let start = JointVector::from([2.7498, -1.0955, 1.6680, 0.9983, 1.5708, -1.9626]);
    let end = JointVector::from([2.9779, -1.0733, 1.6324, 1.0117, 1.5708, -1.7345]);
    let g_start = fk::base_from_tcp(&model, &pen, &start);
    let g_end = fk::base_from_tcp(&model, &pen, &end);
    assert!(
        (g_start.translation().z - 0.05).abs() < 1e-3,
        "{:?}",
        g_start.translation()
    );
    assert!((g_end.translation().z - 0.05).abs() < 1e-3);
    let bar = (g_end.translation() - g_start.translation()).norm();
    assert!((bar - 0.10).abs() < 1e-3, "bar {bar}");
    assert!(
        g_start.rotation_matrix().column(2).z < -0.9999,
        "pen not down"
    );
}

#[test]
fn lu6_solves_and_takes_determinants_as_nalgebra_does_and_refuses_singular_matrices() {
    let mut rng = SmallRng::seed_from_u64(4096);
    let model = DhModel::ur5();
    let tcp = random_tcp(&mut rng);
    for i in 0..4096 {
        // Jacobians of random configurations, and dense random matrices.
        let m = if i % 2 == 0 {
            urdraw_kin::jacobian::body_jacobian(&model, &tcp, &random_q(&mut rng)).0
        } else {
            urdraw_kin::Mat6::from_fn(|_, _| rng.random_range(-1.0..1.0))
        };
        let b = nalgebra::Vector6::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let ours = urdraw_kin::Lu6::new(&m).solve(&b).unwrap();
        let theirs = m.lu().solve(&b).unwrap();
        let scale = theirs.amax().max(1.0) * m.norm() * m.try_inverse().unwrap().norm();
        assert!(
            (ours - theirs).amax() <= 1e-13 * scale,
            "matrix {i}: {ours} against {theirs}"
        );
        assert!((m * ours - b).amax() <= 1e-12 * m.norm() * ours.amax().max(1.0));
        // The determinant, sign included, to rounding of the product of six pivots.
        let (det, reference) = (urdraw_kin::Lu6::new(&m).det(), m.determinant());
        assert!(
            (det - reference).abs() <= 1e-13 * m.norm().powi(6),
            "matrix {i}: det {det} against {reference}"
        );
    }
    // A row swap flips the sign.
    let mut swapped = urdraw_kin::Mat6::identity();
    swapped.swap_rows(0, 4);
    assert_eq!(urdraw_kin::Lu6::new(&swapped).det(), -1.0);
    let mut singular = urdraw_kin::Mat6::from_fn(|r, c| (r * 6 + c) as f64 + 1.0);
    singular.set_column(3, &nalgebra::Vector6::zeros());
    let lu = urdraw_kin::Lu6::new(&singular);
    assert!(!lu.is_invertible());
    assert_eq!(lu.det(), 0.0);
    assert!(lu.solve(&nalgebra::Vector6::repeat(1.0)).is_none());
    assert!(
        singular
            .lu()
            .solve(&nalgebra::Vector6::repeat(1.0))
            .is_none()
    );
}

#[test]
fn the_body_jacobians_rate_of_change_is_the_central_difference_along_the_joint_rates() {
    let mut rng = SmallRng::seed_from_u64(2412);
    for model in UrModel::ALL.iter().map(|m| DhModel::ur(*m)) {
        for i in 0..2048 {
            let tcp = random_tcp(&mut rng);
            let q = random_q(&mut rng);
            let qd = JointVector::from_fn(|_, _| rng.random_range(-2.0..2.0));
            let h = 1e-5;
            let ahead = fk_with_body_jacobian(&model, &tcp, &(q + qd * h)).1;
            let behind = fk_with_body_jacobian(&model, &tcp, &(q - qd * h)).1;
            let reference = (ahead.0 - behind.0) * qd / (2.0 * h);
            let jb = fk_with_body_jacobian(&model, &tcp, &q).1;
            let ours = jb.dot_times(&qd);
            let scale = reference.amax().max(1.0);
            assert!(
                (ours - reference).amax() <= 1e-7 * scale,
                "case {i}: {ours} against {reference}"
            );
        }
    }
}

#[test]
fn the_nearest_representation_is_each_joints_nearest_two_pi_shift_within_the_limits() {
    let mut rng = SmallRng::seed_from_u64(2424);
    let limits = JointLimits::ur([PI; 6]);
    let mut found = 0;
    for i in 0..20_000 {
        let solution = random_q(&mut rng);
        // Current joints anywhere in and beyond the ±2π limits, and now and then huge.
        let scale = if i % 100 == 0 { 1e16 } else { 10.0 };
        let current = JointVector::from_fn(|_, _| rng.random_range(-scale..scale));
        let Some(r) = ik::nearest_representation(&solution, &current, &limits) else {
            // None only if some joint has no shift inside its limits: impossible for ±2π.
            assert!(
                current.iter().any(|c| c.abs() >= 1e15),
                "case {i}: {current:?}"
            );
            continue;
        };
        found += 1;
        for j in 0..6 {
            let (lo, hi) = (limits.position_min_rad[j], limits.position_max_rad[j]);
            assert!(r[j] >= lo && r[j] <= hi, "case {i} joint {j}: {}", r[j]);
            let turns = (r[j] - solution[j]) / TAU;
            assert!(
                (turns - turns.round()).abs() < 1e-9,
                "case {i} joint {j}: {turns}"
            );
            if current[j].abs() < 1e3 {
                for k in [-2.0, -1.0, 1.0, 2.0] {
                    let other = r[j] + k * TAU;
                    if other >= lo && other <= hi {
                        assert!(
                            (r[j] - current[j]).abs() <= (other - current[j]).abs() + 1e-12,
                            "case {i} joint {j}: {} nearer {} than {}",
                            other,
                            current[j],
                            r[j]
                        );
                    }
                }
            }
        }
    }
    assert!(found > 19_000, "{found}");
}

#[test]
fn the_nearest_solution_of_a_set_is_select_nearests_bit_for_bit() {
    let mut rng = SmallRng::seed_from_u64(2425);
    let mut differs_from_first = 0;
    for model in all_models() {
        let pen = random_tcp(&mut rng);
        for i in 0..4096 {
            let q = random_q(&mut rng);
            let pose = fk::base_from_tcp(&model, &pen, &q);
            let solutions = ik::ik_tcp(&model, &pen, &pose, &q);
            // Current joints near the solution, anywhere in and beyond the ±2π limits, near
            // the limits, and now and then huge or NaN.
            let current = match i % 64 {
                0 => JointVector::from_fn(|_, _| rng.random_range(-1e16..1e16)),
                1 => JointVector::from_fn(|j, _| if j == 2 { f64::NAN } else { q[j] }),
                2..=9 => JointVector::from_fn(|_, _| {
                    rng.random_range(6.0..6.3) * if rng.random_bool(0.5) { 1.0 } else { -1.0 }
                }),
                10..=31 => JointVector::from_fn(|_, _| rng.random_range(-10.0..10.0)),
                _ => q + JointVector::from_fn(|_, _| rng.random_range(-0.01..0.01)),
            };
            let limits = model.limits();
            let general = ik::select_nearest(&solutions, &current, limits, |_| true);
            let ours = solutions.nearest(&current, limits);
            let bits =
                |r: &Option<(JointVector, ik::Branch)>| r.map(|(q, b)| (q.map(f64::to_bits), b));
            assert_eq!(bits(&ours), bits(&general), "case {i}: {current:?}");
            if let (Some((_, branch)), Some(first)) = (ours, solutions.iter().next()) {
                differs_from_first += usize::from(branch != first.branch);
            }
        }
    }
    // The choice is made among several branches, not always the first solution's.
    assert!(differs_from_first > 1000, "{differs_from_first}");
}
