//! The batch calls equal the single calls bit for bit, on every model, with a random TCP and
//! the flange, over seeded random configurations mixed with singular ones, unreachable and
//! non-finite poses, and batch lengths that leave a short last block.
use nalgebra::Matrix4;
use rand::{Rng, SeedableRng, rngs::SmallRng};
use urdraw_kin::math::TAU;
use urdraw_kin::model::Structure;
use urdraw_kin::{JointVector, Pose, batch, fk, ik, jacobian};

use crate::kinematics::{all_models, calibrated_ur5, random_tcp};

/// Random joints, with every tenth configuration singular at the wrist (θ5 = 0), the elbow
/// (θ3 = 0) or both, every twentieth the home configuration, and values beyond ±2π.
fn configurations(rng: &mut SmallRng, n: usize) -> Vec<JointVector> {
    (0..n)
        .map(|i| {
            let mut q = JointVector::from_fn(|_, _| rng.random_range(-2.0 * TAU..2.0 * TAU));
            match i % 10 {
                // Home, whose frames have exact zeros of both signs.
                0 if i % 20 == 0 => q = JointVector::zeros(),
                3 => q[4] = 0.0,
                6 => q[2] = 0.0,
                9 => (q[2], q[4]) = (0.0, std::f64::consts::PI),
                _ => {}
            }
            q
        })
        .collect()
}

fn same_bits(a: &Matrix4<f64>, b: &Matrix4<f64>) -> bool {
    a.iter()
        .zip(b.iter())
        .all(|(x, y)| x.to_bits() == y.to_bits())
}

/// A pose's solutions depend on the hint exactly when `used_hint` says so: the callers that
/// solve a batch with one hint (the planner's grid) redo only those.
#[test]
fn solutions_depend_on_the_hint_only_where_they_say_they_used_it() {
    let mut rng = SmallRng::seed_from_u64(31);
    let mut models = all_models();
    models.push(calibrated_ur5());
    let mut singular = 0;
    for model in &models {
        let tcp = random_tcp(&mut rng);
        for q in configurations(&mut rng, 400) {
            let goal = fk::base_from_tcp(model, &tcp, &q);
            let zeros = ik::ik_tcp(model, &tcp, &goal, &JointVector::zeros());
            let other = ik::ik_tcp(model, &tcp, &goal, &q);
            assert_eq!(zeros.used_hint(), other.used_hint());
            if zeros.used_hint() {
                singular += 1;
            } else {
                assert_eq!(
                    zeros.as_slice(),
                    other.as_slice(),
                    "{} at {q:?}",
                    model.name()
                );
            }
        }
    }
    // At least most of the wrist-singular fifth (θ5 = 0 or π) of the configurations.
    assert!(
        singular >= models.len() * 400 / 10,
        "{singular} singular poses"
    );
}

#[test]
fn batches_equal_the_single_calls_bit_for_bit() {
    let mut rng = SmallRng::seed_from_u64(24);
    let mut models = all_models();
    models.push(calibrated_ur5());
    for model in &models {
        // A random TCP, and the flange itself (an identity TCP, which the kernels skip).
        let tcps = [random_tcp(&mut rng), Pose::identity()];
        for (n, tcp) in [0, 1, 7, 9, 1003]
            .into_iter()
            .flat_map(|n| tcps.map(|t| (n, t)))
        {
            let q = configurations(&mut rng, n);
            let poses = batch::fk_batch(model, &tcp, &q);
            let with_jacobians = batch::jacobian_batch(model, &tcp, &q);
            let points = batch::body_points_batch(model, &tcp, &q);
            let dets = batch::det_body_jacobian_batch(model, &q);
            let with_lus = batch::jacobian_lu_batch(model, &tcp, &q);
            assert_eq!(with_lus.len(), n);
            assert_eq!((poses.len(), with_jacobians.len(), points.len()), (n, n, n));
            assert_eq!(dets.len(), n);
            for (i, q) in q.iter().enumerate() {
                let alone = fk::base_from_tcp(model, &tcp, q).to_matrix();
                if tcp.to_matrix() == Matrix4::identity() && model.structure() == Structure::Ur {
                    // T·I is T, exactly: the flange's pose.
                    let flange = fk::base_from_tool0(model, q).to_matrix();
                    assert!(same_bits(&alone, &flange), "{} flange {i}", model.name());
                }
                assert!(
                    same_bits(&poses[i].to_matrix(), &alone),
                    "{} fk {i}",
                    model.name()
                );
                assert_eq!(
                    dets[i].to_bits(),
                    jacobian::det_body_jacobian(model, q).to_bits(),
                    "{} det {i}",
                    model.name()
                );
                let (pose, jb) = jacobian::fk_with_body_jacobian(model, &tcp, q);
                assert!(same_bits(
                    &with_jacobians[i].0.to_matrix(),
                    &pose.to_matrix()
                ));
                let point_bits = |p: &fk::BodyPoints| {
                    let coords = p.joint_origins.iter().chain([&p.tcp]);
                    coords
                        .flat_map(|p| p.coords.map(f64::to_bits).data.0[0])
                        .collect::<Vec<_>>()
                };
                let single = fk::body_points(model, &tcp, q);
                assert_eq!(
                    point_bits(&points[i]),
                    point_bits(&single),
                    "{} points {i}",
                    model.name()
                );
                // The TCP is FK's and the joints are the chain's, to rounding.
                assert!((single.tcp.coords - alone.fixed_view::<3, 1>(0, 3)).norm() < 1e-12);
                let chain = fk::joint_origins(model, q);
                for (a, b) in single.joint_origins.iter().zip(&chain) {
                    assert!((a.coords - b.coords).norm() < 1e-12);
                }
                let (lu_pose, lu_jb, lu) = &with_lus[i];
                assert!(same_bits(&lu_pose.to_matrix(), &pose.to_matrix()));
                let alone = jb.lu();
                assert_eq!(
                    lu.det().to_bits(),
                    alone.det().to_bits(),
                    "{} LU {i}",
                    model.name()
                );
                let rhs = urdraw_kin::Vector6::new(0.1, -0.2, 0.3, -0.4, 0.5, -0.6);
                let solved = |lu: &urdraw_kin::Lu6| lu.solve(&rhs).map(|x| x.map(f64::to_bits));
                assert_eq!(solved(lu), solved(&alone), "{} LU {i}", model.name());
                let jb_bits = |j: &urdraw_kin::Mat6| j.map(f64::to_bits);
                assert_eq!(
                    jb_bits(&lu_jb.0),
                    jb_bits(&jb.0),
                    "{} J_b {i}",
                    model.name()
                );
                assert_eq!(
                    jb_bits(&with_jacobians[i].1.0),
                    jb_bits(&jb.0),
                    "{} J_b {i}",
                    model.name()
                );
            }

            // Goals: the poses of these configurations, some moved out of reach or made NaN.
            let mut goals = poses.clone();
            for (i, goal) in goals.iter_mut().enumerate() {
                match i % 13 {
                    5 => {
                        *goal =
                            Pose::from_parts(urdraw_kin::Vec3::new(3.0, 0.0, 0.0), *goal.rotation())
                    }
                    11 => {
                        *goal = Pose::from_parts(
                            urdraw_kin::Vec3::new(f64::NAN, 0.0, 0.0),
                            *goal.rotation(),
                        )
                    }
                    _ => {}
                }
            }
            let mut hints = q.clone();
            hints.rotate_left(1.min(n));
            for hints in [&hints[..], &hints[..1.min(n)], &[]] {
                let solutions = batch::ik_batch(model, &tcp, &goals, hints);
                assert_eq!(solutions.len(), n);
                for (i, goal) in goals.iter().enumerate() {
                    let hint = hints
                        .get(i)
                        .or(hints.first())
                        .copied()
                        .unwrap_or_else(JointVector::zeros);
                    let alone = ik::ik_tcp(model, &tcp, goal, &hint);
                    let bits = |s: &ik::IkSolutions| {
                        s.iter()
                            .map(|s| (s.q.map(f64::to_bits), s.branch))
                            .collect::<Vec<_>>()
                    };
                    assert_eq!(
                        bits(&solutions[i]),
                        bits(&alone),
                        "{} ik {i} of {n}",
                        model.name()
                    );
                    assert_eq!(solutions[i].used_hint(), alone.used_hint());
                }
            }
        }
    }
}
