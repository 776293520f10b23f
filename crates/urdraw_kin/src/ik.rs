//! Inverse kinematics: every real solution of a flange or TCP pose, each with its branch, and
//! the selection of the one nearest the current joints (SPEC §3).
//!
//! # Algorithm (UR layout)
//!
//! With `o5 = p − d6·z6` the wrist centre:
//! 1. `θ1`: `o5·(s1, −c1, 0) = d4` gives `θ1 = atan2(o5y, o5x) + atan2(d4, ±sqrt(ρ² − d4²))`
//!    (shoulder branch);
//! 2. `θ5`: `cos θ5 = z6·y4`, `|sin θ5| = |z6 × y4|` with `y4 = (s1, −c1, 0)` (wrist branch);
//! 3. `θ6 = atan2(−y6·y4 / s5, x6·y4 / s5)`;
//! 4. `θ2+θ3+θ4` from `x4 = c5·x5 − s5·z6`, `x5 = c6·x6 − s6·y6`;
//! 5. `θ2`, `θ3`: the planar two-link problem for the origin of frame 4 (elbow branch).
//!
//! All square roots and inverse cosines are taken of clamped arguments, so no branch produces
//! NaN. At the wrist singularity (`|sin θ5| < 1e-10`) `θ6` is not determined by the pose and is
//! taken from the caller's hint; the two wrist branches then coincide and one is returned.
//! At the shoulder singularity (`ρ = |d4|`) and the elbow singularity (`θ3 = 0, π`) the two
//! branches coincide and one is returned. An unreachable pose gives an empty set.
//!
//! # General D-H tables
//!
//! For a [`Structure::General`] model (a calibrated robot) the closed form is solved on
//! [`DhModel::nominal_ur`] and each branch is refined with Newton's method on the real model
//! (`q ← q + J_b⁻¹·log(T(q)⁻¹·T_goal)^∨`) until the pose error is below 1e-13 m and rad; a
//! branch that does not converge in 30 iterations is dropped. This is exact for calibration
//! deltas of the usual size (millimetres, milliradians); a table far from the UR layout may
//! lose branches.
//!
//! # Branches
//!
//! UR's documentation names no branches, so urdraw defines them from the configuration, and
//! [`branch_of`] classifies any `q` the same way the solver labels its solutions:
//! - shoulder **right** when the wrist centre's coordinate along `x1` is `≥ 0`
//!   (`a2 c2 + a3 c23 + d5 s234 ≥ 0`), **left** otherwise;
//! - elbow **up** when the elbow lies above the line from the shoulder to the wrist
//!   (`a2·a3·sin θ3·(a2 c2 + a3 c23) < 0`), **down** otherwise;
//! - wrist **up** when `sin θ5 ≥ 0`, **down** otherwise.

use std::fmt;

use crate::fk::UrLengths;
use crate::frame::{Base, Pose, Tcp, Tool0};
use crate::jacobian::fk_with_body_jacobian;
use crate::lanes::{Real, V3};
use crate::math::{JointVector, TAU, atan2_n, sin_cos_n, wrap_small, wrap_to_pi};

const PI: f64 = std::f64::consts::PI;
use crate::model::{DhModel, JointLimits, Structure};
use crate::se3::error_twist;

/// Which side of the shoulder the arm works on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shoulder {
    /// Wrist centre at a negative coordinate along `x1`.
    Left,
    /// Wrist centre at a non-negative coordinate along `x1`.
    Right,
}

/// Whether the elbow is above or below the shoulder–wrist line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Elbow {
    /// Above the shoulder–wrist line.
    Up,
    /// Below it.
    Down,
}

/// The sign of `sin θ5`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Wrist {
    /// `sin θ5 ≥ 0`.
    Up,
    /// `sin θ5 < 0`.
    Down,
}

/// One of the (up to) eight IK branches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Branch {
    /// Shoulder side.
    pub shoulder: Shoulder,
    /// Elbow side.
    pub elbow: Elbow,
    /// Wrist side.
    pub wrist: Wrist,
}

impl fmt::Display for Branch {
    /// `shoulder_left/elbow_up/wrist_down` and the like.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let shoulder = match self.shoulder {
            Shoulder::Left => "left",
            Shoulder::Right => "right",
        };
        let elbow = match self.elbow {
            Elbow::Up => "up",
            Elbow::Down => "down",
        };
        let wrist = match self.wrist {
            Wrist::Up => "up",
            Wrist::Down => "down",
        };
        write!(f, "shoulder_{shoulder}/elbow_{elbow}/wrist_{wrist}")
    }
}

/// One IK solution: joint angles in `(−π, π]` and the branch they belong to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSolution {
    /// Joint angles, rad, each wrapped into `(−π, π]`.
    pub q: JointVector,
    /// The branch.
    pub branch: Branch,
}

/// The real solutions of one pose: at most eight, held inline (no allocation).
#[derive(Clone, Copy, Debug)]
pub struct IkSolutions {
    items: [IkSolution; 8],
    len: usize,
    used_hint: bool,
}

impl IkSolutions {
    /// No solutions, from a constant: built at run time, the eight empty slots were written
    /// to the stack field by field (around `IkSolution`'s padding) and read back whole, a
    /// store-to-load forwarding stall for every slot.
    #[inline(always)]
    fn new() -> Self {
        const EMPTY: IkSolutions = IkSolutions {
            items: [IkSolution {
                q: JointVector::from_array_storage(nalgebra::ArrayStorage([[0.0; 6]; 1])),
                branch: Branch {
                    shoulder: Shoulder::Right,
                    elbow: Elbow::Up,
                    wrist: Wrist::Up,
                },
            }; 8],
            len: 0,
            used_hint: false,
        };
        EMPTY
    }
    fn push(&mut self, solution: IkSolution) {
        if self.len < 8 {
            self.items[self.len] = solution;
            self.len += 1;
        }
    }
    /// The solutions.
    pub fn as_slice(&self) -> &[IkSolution] {
        &self.items[..self.len]
    }
    /// How many solutions there are.
    pub fn len(&self) -> usize {
        self.len
    }
    /// True when the pose is unreachable.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// True when some solution took a joint from the hint: the pose is singular (the wrist,
    /// or the wrist centre on the base axis) and does not determine that joint. Otherwise the
    /// solutions do not depend on the hint at all.
    pub fn used_hint(&self) -> bool {
        self.used_hint
    }
    /// Iterates over the solutions.
    pub fn iter(&self) -> std::slice::Iter<'_, IkSolution> {
        self.as_slice().iter()
    }

    /// [`select_nearest`] of these solutions accepting every one, bit for bit: the nearest to
    /// `q_current` after each joint's 2π representation, and its branch. Every joint of
    /// every solution is wrapped at once, joint by joint across the solutions (eight lanes,
    /// compiled for the widest SIMD this CPU has, as the closed form is), rather than
    /// solution by solution; [`nearest_representation`] remains for a solution with a joint
    /// outside its limits, and the general path for differences that are huge or NaN.
    pub fn nearest(
        &self,
        q_current: &JointVector,
        limits: &JointLimits,
    ) -> Option<(JointVector, Branch)> {
        struct Nearest<'a> {
            solutions: &'a IkSolutions,
            q_current: &'a JointVector,
            limits: &'a JointLimits,
        }
        impl pulp::WithSimd for Nearest<'_> {
            type Output = Option<(JointVector, Branch)>;
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _: S) -> Self::Output {
                self.solutions.nearest_here(self.q_current, self.limits)
            }
        }
        pulp::Arch::new().dispatch(Nearest {
            solutions: self,
            q_current,
            limits,
        })
    }

    /// [`IkSolutions::nearest`] for the SIMD width of its caller.
    #[inline(always)]
    fn nearest_here(
        &self,
        q_current: &JointVector,
        limits: &JointLimits,
    ) -> Option<(JointVector, Branch)> {
        // Joint-major: `nearest[i][k]` is joint i of solution k, moved next to `q_current`.
        let mut nearest = [[0.0; 8]; 6];
        let mut squares = [0.0; 8];
        let mut inside = [true; 8];
        let mut small = true;
        for i in 0..6 {
            let (c, lo, hi) = (
                q_current[i],
                limits.position_min_rad[i],
                limits.position_max_rad[i],
            );
            let d: [f64; 8] = std::array::from_fn(|k| self.items[k].q[i] - c);
            for k in 0..8 {
                small &= d[k].abs() < 1.0e15;
                let v = c + wrap_small(d[k]);
                nearest[i][k] = v;
                inside[k] &= (v >= lo) & (v <= hi);
                // (q − q_current).norm()'s terms, summed in its order.
                let e = v - c;
                squares[k] += e * e;
            }
        }
        if !small {
            return select_nearest(self, q_current, limits, |_| true);
        }
        // The best solution's index (its joints are gathered once, at the end) or, for one
        // outside the limits, its joints shifted.
        let mut best: Option<(f64, usize, Option<JointVector>)> = None;
        for (k, solution) in self.as_slice().iter().enumerate() {
            let (shifted, distance) = if inside[k] {
                (None, squares[k].sqrt())
            } else {
                match nearest_representation(&solution.q, q_current, limits) {
                    Some(q) => (Some(q), (q - q_current).norm()),
                    None => continue,
                }
            };
            if best.as_ref().is_some_and(|(d, _, _)| *d <= distance) {
                continue;
            }
            best = Some((distance, k, shifted));
        }
        best.map(|(_, k, shifted)| {
            let q = shifted.unwrap_or_else(|| JointVector::from_fn(|i, _| nearest[i][k]));
            (q, self.items[k].branch)
        })
    }
}

impl<'a> IntoIterator for &'a IkSolutions {
    type Item = &'a IkSolution;
    type IntoIter = std::slice::Iter<'a, IkSolution>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

/// Below this `|sin θ5|` the wrist is singular and `θ6` comes from the hint.
///
/// Near the shoulder singularity `θ1` carries rounding error of order 1e-12 rad (the root of a
/// difference of nearly equal squares), which puts noise of that size into `sin θ5`: below
/// 1e-10 the pose's own `θ6` is noise, and the hint is the better answer.
pub const WRIST_SINGULAR_SIN: f64 = 1e-10;
/// Below this `ρ²` (m², ρ the wrist centre's distance from the base axis) `θ1` comes from the
/// hint.
const ON_BASE_AXIS_RHO_SQ: f64 = 1e-24;
/// How far `cos θ3` may exceed 1 and still count as reachable (the arm fully stretched): the
/// pose is then reproduced to about 2e-11 m.
const ELBOW_REACH_SLACK: f64 = 1e-10;

/// Every real solution for the flange pose `base_from_tool0`.
///
/// `hint` (rad) supplies the joints the pose does not determine: `θ6` at the wrist
/// singularity, `θ1` when the wrist centre is on the base axis of a model with `d4 = 0`.
/// Pass the current joints.
pub fn ik_tool0(
    model: &DhModel,
    base_from_tool0: &Pose<Base, Tool0>,
    hint: &JointVector,
) -> IkSolutions {
    match model.structure() {
        Structure::Ur => closed_form(model, base_from_tool0, hint, Reach::Exact),
        Structure::General => {
            // Seeds from the nominal layout, clamped: a pose just out of the nominal arm's reach
            // can be inside the calibrated arm's.
            let seeds = closed_form(&model.nominal_ur(), base_from_tool0, hint, Reach::Clamped);
            let mut out = IkSolutions::new();
            out.used_hint = seeds.used_hint;
            for seed in &seeds {
                if let Some(q) = refine(model, base_from_tool0, &seed.q) {
                    let is_new = out
                        .iter()
                        .all(|s| (0..6).any(|i| wrap_to_pi(s.q[i] - q[i]).abs() > 1e-9));
                    if is_new {
                        out.push(IkSolution {
                            q,
                            branch: branch_of(model, &q),
                        });
                    }
                }
            }
            out
        }
    }
}

/// Every real solution for the TCP pose `base_from_tcp` (converted to a flange target through
/// `tool0_from_tcp`, SPEC §3).
///
/// ```
/// use urdraw_kin::{DhModel, JointVector, fk, ik, model::tool0_from_pen};
///
/// let ur5 = DhModel::ur5();
/// let pen = tool0_from_pen();
/// let q = JointVector::from([0.3, -1.2, 1.4, -1.6, -1.5, 0.7]);
/// let goal = fk::base_from_tcp(&ur5, &pen, &q);
/// let solutions = ik::ik_tcp(&ur5, &pen, &goal, &q);
/// assert_eq!(solutions.len(), 8); // shoulder × elbow × wrist
/// for s in &solutions {
///     // Every solution reproduces the pose, and is labelled with its branch.
///     let reached = fk::base_from_tcp(&ur5, &pen, &s.q);
///     assert!((reached.translation() - goal.translation()).norm() < 1e-12);
///     assert_eq!(ik::branch_of(&ur5, &s.q), s.branch);
/// }
/// ```
pub fn ik_tcp(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    base_from_tcp: &Pose<Base, Tcp>,
    hint: &JointVector,
) -> IkSolutions {
    ik_tool0(model, &(*base_from_tcp * tool0_from_tcp.inverse()), hint)
}

/// Whether the closed form drops unreachable branches or clamps them (for Newton seeds).
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Reach {
    /// Drop the branches that do not reach.
    Exact,
    /// Clamp them onto the nearest reachable configuration (Newton seeds).
    Clamped,
}

/// The closed form of one pose, compiled for the widest SIMD this CPU has (`pulp`'s run-time
/// dispatch, as the batches): its lane-wise arrays of eight atan2s then take one or two
/// registers instead of four SSE2 pairs (330 → 247 ns a pose on AVX-512). The arithmetic is
/// the same IEEE operations whatever the width, so the answers are bit for bit those of
/// every other build and of `ik_batch`.
fn closed_form(
    model: &DhModel,
    base_from_tool0: &Pose<Base, Tool0>,
    hint: &JointVector,
    reach: Reach,
) -> IkSolutions {
    struct One<'a> {
        model: &'a DhModel,
        base_from_tool0: &'a Pose<Base, Tool0>,
        hint: &'a JointVector,
        reach: Reach,
    }
    impl pulp::WithSimd for One<'_> {
        type Output = IkSolutions;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) -> IkSolutions {
            closed_form_here(self.model, self.base_from_tool0, self.hint, self.reach)
        }
    }
    pulp::Arch::new().dispatch(One {
        model,
        base_from_tool0,
        hint,
        reach,
    })
}

/// [`closed_form`] for the SIMD width of its caller.
#[inline(always)]
fn closed_form_here(
    model: &DhModel,
    base_from_tool0: &Pose<Base, Tool0>,
    hint: &JointVector,
    reach: Reach,
) -> IkSolutions {
    let r = base_from_tool0.rotation_matrix();
    let column = |j: usize| V3::new(r[(0, j)], r[(1, j)], r[(2, j)]);
    let t = base_from_tool0.translation();
    let (hint_sines, hint_cosines) = sin_cos_n(&[hint[0], hint[5]]);
    let lengths = UrLengths::of(model);
    let stages = closed_form_stages(
        &lengths,
        &Goal {
            x6: column(0),
            y6: column(1),
            z6: column(2),
            p: V3::new(t.x, t.y, t.z),
            hint_sin: hint_sines,
            hint_cos: hint_cosines,
        },
    );
    assemble(&lengths, base_from_tool0, &stages, 0, hint, reach)
}

/// A flange pose and the hint's `θ1` and `θ6` (their sines and cosines) as the closed form's
/// stages take them, for one pose or a batch's lanes.
#[derive(Clone, Copy)]
pub(crate) struct Goal<R> {
    pub x6: V3<R>,
    pub y6: V3<R>,
    pub z6: V3<R>,
    pub p: V3<R>,
    pub hint_sin: [R; 2],
    pub hint_cos: [R; 2],
}

/// Every angle of every branch, before the branches are told apart and assembled.
#[derive(Clone, Copy)]
pub(crate) struct Stages<R> {
    /// `ρ² − d4²` (ρ the wrist centre's distance from the base axis) and its clamped root.
    radicand: R,
    root: R,
    /// ρ²: below 1e-24 the wrist centre is on the base axis and θ1 comes from the hint.
    rho_sq: R,
    /// `|sin θ5|` per shoulder: below [`WRIST_SINGULAR_SIN`] the wrist is singular.
    s5_abs: [R; 2],
    /// Lane `k` per shoulder: θ1 in `k`, θ5 in `2 + k`, θ6 in `4 + k`, θ234 in `6 + k`, all of
    /// the wrist-up branch.
    stage1: [R; 8],
    /// Per shoulder and wrist (`2k + w`): the frame-4 origin in the arm's plane (`x` radial,
    /// `y` up from the shoulder), `cos θ3` before and after clamping, and `|sin θ3|`.
    x: [R; 4],
    y: [R; 4],
    c3_raw: [R; 4],
    c3: [R; 4],
    s3_abs: [R; 4],
    /// The elbow-up `θ3` per shoulder and wrist.
    theta3_up: [R; 4],
    /// `θ2` per shoulder, wrist and elbow (`2·(2k + w) + e`).
    theta2: [R; 8],
    /// `θ4 = θ234 − θ2 − θ3` wrapped, per shoulder, wrist and elbow (as `theta2`).
    theta4: [R; 8],
    /// The wrist-down `θ6 + π` wrapped, per shoulder.
    theta6_down: [R; 2],
}

/// The closed form's three stages of independent angles, each stage's atan2s in one
/// lane-wise call: per shoulder θ1, θ5, θ6, θ234 (8 lanes); per shoulder and wrist θ3 (4
/// lanes); per shoulder, wrist and elbow θ2 (8 lanes). Branches that coincide or cannot reach
/// are computed too, and dropped when the solutions are assembled. The choices that depend on
/// the data (a singular wrist or shoulder) are selects, so that a batch's lanes can differ.
#[inline(always)]
pub(crate) fn closed_form_stages<R: Real>(l: &UrLengths, goal: &Goal<R>) -> Stages<R> {
    let Goal { x6, y6, z6, p, .. } = *goal;
    let k = |v: f64| p.x.splat(v);
    let (a2, a3, d1, d4, d5) = (l.a2, l.a3, l.d1, l.d4, l.d5);
    let o5 = p.sub(z6.scale_f(l.d6));
    let inv_2a2a3 = 0.5 / (a2 * a3);
    let rho_sq = o5.x * o5.x + o5.y * o5.y;
    let radicand = rho_sq - d4 * d4;
    let root = radicand.max(k(0.0)).sqrt();
    let on_base_axis = rho_sq.lt(k(ON_BASE_AXIS_RHO_SQ));

    // Stage 1, lane k per shoulder: θ1 in lane k, θ5 in 2 + k, θ6 in 4 + k, θ234 in 6 + k,
    // all of the wrist-up branch (wrist down is θ5 → −θ5, θ6 → θ6 + π, θ234 → θ234 + π).
    let mut sines = [k(0.0); 8];
    let mut cosines = [k(0.0); 8];
    let mut s5_abs = [k(0.0); 2];
    let mut frame1 = [(k(0.0), k(0.0), k(0.0), k(0.0)); 2];
    for (lane, sign1) in [1.0, -1.0].into_iter().enumerate() {
        // θ1 = atan2(o5y, o5x) + atan2(d4, ±root), its sine and cosine by the addition
        // formulas (|o5_xy| = ρ, so the pair is already unit length up to rounding).
        let sr = o5.y * sign1 * root + o5.x * d4;
        let cr = o5.x * sign1 * root - o5.y * d4;
        let inv_n = k(1.0) / (sr * sr + cr * cr).sqrt();
        let s1 = R::select(on_base_axis, goal.hint_sin[0], sr * inv_n);
        let c1 = R::select(on_base_axis, goal.hint_cos[0], cr * inv_n);
        let y4 = V3::new(s1, -c1, k(0.0));
        let radial = V3::new(c1, s1, k(0.0));
        let c5 = z6.dot(y4).clamp(-1.0, 1.0);
        let s5 = z6.cross(y4).norm();
        let wrist_singular = s5.lt(k(WRIST_SINGULAR_SIN));
        let s5_up = R::select(wrist_singular, k(0.0), s5);
        let (sr, cr) = (-y6.dot(y4), x6.dot(y4));
        let inv_n = k(1.0) / (sr * sr + cr * cr).sqrt();
        let s6 = R::select(wrist_singular, goal.hint_sin[1], sr * inv_n);
        let c6 = R::select(wrist_singular, goal.hint_cos[1], cr * inv_n);
        let x4 = x6
            .scale(c6)
            .sub(y6.scale(s6))
            .scale(c5)
            .sub(z6.scale(s5_up));
        let (sr, cr) = (x4.z, x4.dot(radial));
        let n = (sr * sr + cr * cr).sqrt();
        let has_direction = n.gt(k(0.0));
        let s234 = R::select(has_direction, sr * (k(1.0) / n), k(0.0));
        let c234 = R::select(has_direction, cr * (k(1.0) / n), k(1.0));
        for (angle, (s, c)) in [(s1, c1), (s5_up, c5), (s6, c6), (s234, c234)]
            .into_iter()
            .enumerate()
        {
            (sines[2 * angle + lane], cosines[2 * angle + lane]) = (s, c);
        }
        s5_abs[lane] = s5;
        frame1[lane] = (s1, c1, s234, c234);
    }
    let stage1 = atan2_n(&sines, &cosines);

    // Stage 2, lane 2k + w per shoulder and wrist: the planar two-link problem for the
    // origin of frame 4.
    let mut x = [k(0.0); 4];
    let mut y = [k(0.0); 4];
    let mut c3_raw = [k(0.0); 4];
    let mut c3 = [k(0.0); 4];
    let mut s3_abs = [k(0.0); 4];
    for (shoulder, &(s1, c1, s234, c234)) in frame1.iter().enumerate() {
        for (w, sign5) in [1.0, -1.0].into_iter().enumerate() {
            let lane = 2 * shoulder + w;
            let z4 = V3::new(c1 * s234, s1 * s234, -c234).scale_f(sign5);
            let o4 = o5.sub(z4.scale_f(d5));
            x[lane] = o4.dot(V3::new(c1, s1, k(0.0)));
            y[lane] = o4.z - d1;
            c3_raw[lane] = (x[lane] * x[lane] + y[lane] * y[lane] - a2 * a2 - a3 * a3) * inv_2a2a3;
            c3[lane] = c3_raw[lane].clamp(-1.0, 1.0);
            s3_abs[lane] = ((k(1.0) - c3[lane]) * (k(1.0) + c3[lane]))
                .max(k(0.0))
                .sqrt();
        }
    }
    let theta3_up = atan2_n(&s3_abs, &c3);

    // Stage 3, lane 2·(2k + w) + e per shoulder, wrist and elbow:
    // θ2 = atan2(y, x) − atan2(k2, k1), as one atan2 of the quotient.
    let mut num = [k(0.0); 8];
    let mut den = [k(0.0); 8];
    for l in 0..4 {
        for (e, sign3) in [1.0, -1.0].into_iter().enumerate() {
            let (k1, k2) = (c3[l] * a3 + a2, s3_abs[l] * (a3 * sign3));
            num[2 * l + e] = y[l] * k1 - x[l] * k2;
            den[2 * l + e] = x[l] * k1 + y[l] * k2;
        }
    }
    let theta2 = atan2_n(&num, &den);

    // Stage 4, the angles that follow: θ4 per shoulder, wrist and elbow, and the wrist-down
    // θ6 per shoulder, wrapped lane-wise.
    let mut theta4 = [k(0.0); 8];
    for lane in 0..4 {
        let theta234 = if lane % 2 == 0 {
            stage1[6 + lane / 2]
        } else {
            stage1[6 + lane / 2] + PI
        };
        for (e, sign3) in [1.0, -1.0].into_iter().enumerate() {
            let theta3 = theta3_up[lane] * sign3;
            theta4[2 * lane + e] = wrap_small(theta234 - theta2[2 * lane + e] - theta3);
        }
    }
    let theta6_down = [wrap_small(stage1[4] + PI), wrap_small(stage1[5] + PI)];
    Stages {
        radicand,
        root,
        rho_sq,
        s5_abs,
        stage1,
        x,
        y,
        c3_raw,
        c3,
        s3_abs,
        theta3_up,
        theta2,
        theta4,
        theta6_down,
    }
}

/// The solutions of lane `i` of `stages`, in branch order: the branches that exist, each
/// labelled. `base_from_tool0` is that lane's goal (checked to be finite). Inlined into
/// the batch's loop over its lanes (8% fewer instructions a pose than a call each).
#[inline(always)]
pub(crate) fn assemble<R: Real>(
    l: &UrLengths,
    base_from_tool0: &Pose<Base, Tool0>,
    stages: &Stages<R>,
    i: usize,
    hint: &JointVector,
    reach: Reach,
) -> IkSolutions {
    const SHOULDERS: [(Shoulder, f64); 2] = [(Shoulder::Right, 1.0), (Shoulder::Left, -1.0)];
    const WRISTS: [(Wrist, f64); 2] = [(Wrist::Up, 1.0), (Wrist::Down, -1.0)];
    const ELBOW_SIGNS: [f64; 2] = [1.0, -1.0];
    let mut out = IkSolutions::new();
    // NaN or an infinity anywhere makes the sum one; a finite pose this far out (its sum
    // overflowing) would reach nothing either.
    let r = base_from_tool0.rotation_matrix();
    let t = base_from_tool0.translation();
    if !(t.x + t.y + t.z + r.iter().sum::<f64>()).is_finite() {
        return out;
    }
    let at = |v: &R| v.lanes()[i];
    if at(&stages.radicand) < -1e-14 && reach == Reach::Exact {
        return out; // the wrist centre is closer to the base axis than the shoulder offset
    }
    let (a2, a3) = (l.a2, l.a3);
    let root = at(&stages.root);
    out.used_hint = at(&stages.rho_sq) < ON_BASE_AXIS_RHO_SQ;
    for (k, &(shoulder, sign1)) in SHOULDERS.iter().enumerate() {
        if sign1 < 0.0 && root == 0.0 {
            break; // shoulder singularity: both branches coincide
        }
        let wrist_singular = at(&stages.s5_abs[k]) < WRIST_SINGULAR_SIN;
        let theta1 = at(&stages.stage1[k]);
        let theta5_up = at(&stages.stage1[2 + k]);
        out.used_hint |= wrist_singular;
        let theta6_up = if wrist_singular {
            hint[5]
        } else {
            at(&stages.stage1[4 + k])
        };
        let theta234_up = at(&stages.stage1[6 + k]);
        for (w, &(wrist, sign5)) in WRISTS.iter().enumerate() {
            if sign5 < 0.0 && wrist_singular {
                break;
            }
            let lane = 2 * k + w;
            let (x, y) = (at(&stages.x[lane]), at(&stages.y[lane]));
            let (c3, s3_abs) = (at(&stages.c3[lane]), at(&stages.s3_abs[lane]));
            let reachable = at(&stages.c3_raw[lane]).abs() <= 1.0 + ELBOW_REACH_SLACK
                || reach == Reach::Clamped;
            if !reachable {
                continue; // this shoulder/wrist pair cannot reach: the arm is too short
            }
            let (theta5, theta6, theta234) = if sign5 > 0.0 {
                (theta5_up, theta6_up, theta234_up)
            } else {
                (-theta5_up, at(&stages.theta6_down[k]), theta234_up + PI)
            };
            let x_sign = if x < 0.0 { -1.0 } else { 1.0 };
            for (e, &sign3) in ELBOW_SIGNS.iter().enumerate() {
                if sign3 < 0.0 && s3_abs == 0.0 {
                    break; // elbow singularity: both branches coincide
                }
                let theta3 = sign3 * at(&stages.theta3_up[lane]);
                let (k1, k2) = (c3 * a3 + a2, s3_abs * (a3 * sign3));
                let (theta2, theta4) = if x.abs() + y.abs() < 1e-15 && k1.abs() + k2.abs() < 1e-15 {
                    out.used_hint = true;
                    (hint[1], wrap_to_pi(theta234 - hint[1] - theta3))
                } else {
                    (
                        at(&stages.theta2[2 * lane + e]),
                        at(&stages.theta4[2 * lane + e]),
                    )
                };
                let q = JointVector::from([theta1, theta2, theta3, theta4, theta5, theta6]);
                if q.iter().all(|v| v.is_finite()) {
                    let elbow = if a2 * a3 * sign3 * x_sign < 0.0 {
                        Elbow::Up
                    } else {
                        Elbow::Down
                    };
                    out.push(IkSolution {
                        q,
                        branch: Branch {
                            shoulder,
                            elbow,
                            wrist,
                        },
                    });
                }
            }
        }
    }
    out
}

fn refine(model: &DhModel, goal: &Pose<Base, Tool0>, q0: &JointVector) -> Option<JointVector> {
    let flange = Pose::<Tool0, Tcp>::identity();
    let mut q = *q0;
    for _ in 0..30 {
        let (pose, jb) = fk_with_body_jacobian(model, &flange, &q);
        let err = error_twist(&(pose * flange.inverse()), goal).0;
        if err.v.norm() < 1e-13 && err.w.norm() < 1e-13 {
            return Some(q.map(wrap_to_pi));
        }
        let dq = jb.0.lu().solve(&(-err.to_vector()))?;
        if !dq.iter().all(|v| v.is_finite()) {
            return None;
        }
        q += dq;
    }
    None
}

/// The branch of configuration `q` (rad), by the definitions in the module docs.
pub fn branch_of(model: &DhModel, q: &JointVector) -> Branch {
    let (a2, a3, d5) = (model.a_m()[1], model.a_m()[2], model.d_m()[4]);
    let c2 = q[1].cos();
    let c23 = (q[1] + q[2]).cos();
    let s234 = (q[1] + q[2] + q[3]).sin();
    let x_elbow_plane = a2 * c2 + a3 * c23;
    let shoulder = if x_elbow_plane + d5 * s234 >= 0.0 {
        Shoulder::Right
    } else {
        Shoulder::Left
    };
    let x_sign = if x_elbow_plane < 0.0 { -1.0 } else { 1.0 };
    let elbow = if a2 * a3 * q[2].sin() * x_sign < 0.0 {
        Elbow::Up
    } else {
        Elbow::Down
    };
    let wrist = if q[4].sin() >= 0.0 {
        Wrist::Up
    } else {
        Wrist::Down
    };
    Branch {
        shoulder,
        elbow,
        wrist,
    }
}

/// The representation of `q_solution` (each joint shifted by a multiple of 2π) nearest to
/// `q_current` joint by joint, within `limits`; `None` when some joint has no representation
/// inside its limits.
pub fn nearest_representation(
    q_solution: &JointVector,
    q_current: &JointVector,
    limits: &JointLimits,
) -> Option<JointVector> {
    // Each joint within π of the current one, all six together, without a branch (the
    // common case: no other representation is nearer, and it is within the limits); the
    // differences wrapped lane-wise (`wrap_small`, `wrap_to_pi`'s arithmetic) unless one is
    // huge or NaN.
    let mut q = JointVector::zeros();
    let difference: [f64; 6] = std::array::from_fn(|i| q_solution[i] - q_current[i]);
    let small = difference.iter().all(|d| d.abs() < 1.0e15);
    let wrapped = if small {
        difference.map(wrap_small)
    } else {
        difference.map(wrap_to_pi)
    };
    let mut inside = true;
    for i in 0..6 {
        let nearest = q_current[i] + wrapped[i];
        q[i] = nearest;
        inside &= (nearest >= limits.position_min_rad[i]) & (nearest <= limits.position_max_rad[i]);
    }
    if inside {
        return Some(q);
    }
    for i in 0..6 {
        let (lo, hi) = (limits.position_min_rad[i], limits.position_max_rad[i]);
        let nearest = q[i];
        if nearest >= lo && nearest <= hi {
            continue;
        }
        let mut best: Option<f64> = None;
        for k in -2..=2 {
            let candidate = nearest + TAU * f64::from(k);
            if candidate >= lo && candidate <= hi {
                let better = best
                    .is_none_or(|b| (candidate - q_current[i]).abs() < (b - q_current[i]).abs());
                if better {
                    best = Some(candidate);
                }
            }
        }
        q[i] = best?;
    }
    Some(q)
}

/// Among `solutions`, the one nearest to `q_current` (Euclidean distance in joint space, after
/// choosing each joint's 2π representation by [`nearest_representation`]) that `accept`s.
/// Returns the adjusted joints and the branch.
pub fn select_nearest<'a>(
    solutions: impl IntoIterator<Item = &'a IkSolution>,
    q_current: &JointVector,
    limits: &JointLimits,
    mut accept: impl FnMut(&JointVector) -> bool,
) -> Option<(JointVector, Branch)> {
    let mut best: Option<(f64, JointVector, Branch)> = None;
    for solution in solutions {
        let Some(q) = nearest_representation(&solution.q, q_current, limits) else {
            continue;
        };
        let distance = (q - q_current).norm();
        if best.as_ref().is_some_and(|(d, _, _)| *d <= distance) || !accept(&q) {
            continue;
        }
        best = Some((distance, q, solution.branch));
    }
    best.map(|(_, q, branch)| (q, branch))
}
