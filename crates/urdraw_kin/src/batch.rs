//! Batches: FK, FK + body Jacobian and IK of many configurations or poses at once.
//!
//! For the UR layout the closed forms run on blocks of configurations side by side, one per
//! SIMD lane (structure of arrays inside, `crate::lanes`): 8 with AVX-512, 4 with AVX2, 1
//! without either, chosen at run time by the CPU's features (`pulp`'s dispatch), so one binary
//! runs everywhere. The kernels are the single calls' own, generic over the
//! number type: a batch's results are bit for bit those of [`fk::base_from_tcp`],
//! [`jacobian::fk_with_body_jacobian`] and [`ik::ik_tcp`] (tested), whatever the CPU.
//!
//! Other D-H tables ([`Structure::General`]) are computed one by one with the single calls.
//!
//! [`fk::base_from_tcp`]: crate::fk::base_from_tcp
//! [`jacobian::fk_with_body_jacobian`]: crate::jacobian::fk_with_body_jacobian
//! [`ik::ik_tcp`]: crate::ik::ik_tcp

use pulp::{Arch, Simd, WithSimd};

use crate::fk::{self, BodyPoints, ChainUr, TcpParts, UrLengths, chain_ur_r, pose_from_lanes};
use crate::frame::{Base, Pose, Tcp, Tool0};
use crate::ik::{self, Goal, IkSolutions, Reach, assemble, closed_form_stages};
use crate::jacobian::{self, BodyJacobian, DetLengths, Lu6, body_jacobian_r, det_body_jacobian_r};
use crate::lanes::{Real, V3, Wide};
use crate::math::{JointVector, Mat6, sin_cos_n};
use crate::model::{DhModel, Structure};

/// `T_base_tcp` of every configuration in `q` (rad), as [`fk::base_from_tcp`] computes it.
///
/// ```
/// use urdraw_kin::{DhModel, JointVector, batch, fk, model::tool0_from_pen};
///
/// let ur5 = DhModel::ur5();
/// let pen = tool0_from_pen();
/// let q: Vec<JointVector> = (0..10).map(|i| JointVector::repeat(0.1 * i as f64)).collect();
/// let poses = batch::fk_batch(&ur5, &pen, &q);
/// for (pose, q) in poses.iter().zip(&q) {
///     assert_eq!(pose.to_matrix(), fk::base_from_tcp(&ur5, &pen, q).to_matrix());
/// }
/// ```
pub fn fk_batch(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    q: &[JointVector],
) -> Vec<Pose<Base, Tcp>> {
    chain_batch(model, tool0_from_tcp, q)
}

/// `(T_base_tcp, J_b)` of every configuration in `q` (rad), as
/// [`jacobian::fk_with_body_jacobian`] computes them.
pub fn jacobian_batch(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    q: &[JointVector],
) -> Vec<(Pose<Base, Tcp>, BodyJacobian)> {
    chain_batch(model, tool0_from_tcp, q)
}

/// [`jacobian_batch`] with each `J_b`'s [`Lu6`], factorised in the SIMD lanes too ([`Lu6`]'s
/// steps lane by lane, bit for bit [`BodyJacobian::lu`]): what a joint-rate solve at many
/// configurations needs (the planner's, at every grid point).
pub fn jacobian_lu_batch(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    q: &[JointVector],
) -> Vec<(Pose<Base, Tcp>, BodyJacobian, Lu6)> {
    chain_batch(model, tool0_from_tcp, q)
}

/// [`fk::body_points`] of every configuration of `q` (rad), in SIMD lanes (bit for bit the
/// single call's): where the safety checks' spheres and the TCP are.
pub fn body_points_batch(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    q: &[JointVector],
) -> Vec<BodyPoints> {
    chain_batch(model, tool0_from_tcp, q)
}

/// [`jacobian::det_body_jacobian`] of every configuration in `q` (rad), in SIMD lanes, bit for
/// bit the single call's (for a D-H table other than the UR layout, its nominal UR's value,
/// as the single call).
pub fn det_body_jacobian_batch(model: &DhModel, q: &[JointVector]) -> Vec<f64> {
    let mut out = Vec::with_capacity(q.len());
    Arch::new().dispatch(DetBlocks {
        lengths: &DetLengths::of(model),
        q,
        out: &mut out,
    });
    out
}

/// The determinants of `q` into `out`, block by block.
struct DetBlocks<'a> {
    lengths: &'a DetLengths,
    q: &'a [JointVector],
    out: &'a mut Vec<f64>,
}

impl WithSimd for DetBlocks<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        for block in self.q.chunks(S::F64_LANES) {
            let det = det_body_jacobian_r(self.lengths, &load(simd, block));
            self.out.extend_from_slice(&det.lanes()[..block.len()]);
        }
    }
}

/// What a batch over the frames yields for each configuration: the TCP pose ([`fk_batch`]),
/// the pose and `J_b` ([`jacobian_batch`]), or the bodies' points ([`body_points_batch`]).
trait FromFrames: Sized {
    /// The single call's answer (for D-H tables other than the UR layout).
    fn single(model: &DhModel, tool0_from_tcp: &Pose<Tool0, Tcp>, q: &JointVector) -> Self;
    /// Lanes `0..n` of one block's frames, the TCP's axes and origin, into `out`.
    fn push_lanes<R: Real>(
        frames: &ChainUr<R>,
        axes: &[V3<R>; 3],
        origin_m: &V3<R>,
        n: usize,
        out: &mut Vec<Self>,
    );
}

impl FromFrames for Pose<Base, Tcp> {
    fn single(model: &DhModel, tool0_from_tcp: &Pose<Tool0, Tcp>, q: &JointVector) -> Self {
        fk::base_from_tcp(model, tool0_from_tcp, q)
    }
    #[inline(always)]
    fn push_lanes<R: Real>(
        _: &ChainUr<R>,
        axes: &[V3<R>; 3],
        origin_m: &V3<R>,
        n: usize,
        out: &mut Vec<Self>,
    ) {
        out.extend((0..n).map(|i| pose_from_lanes(axes, origin_m, i)));
    }
}

impl FromFrames for BodyPoints {
    fn single(model: &DhModel, tool0_from_tcp: &Pose<Tool0, Tcp>, q: &JointVector) -> Self {
        fk::body_points(model, tool0_from_tcp, q)
    }
    #[inline(always)]
    fn push_lanes<R: Real>(
        frames: &ChainUr<R>,
        _: &[V3<R>; 3],
        origin_m: &V3<R>,
        n: usize,
        out: &mut Vec<Self>,
    ) {
        out.extend((0..n).map(|i| frames.body_points(origin_m, i)));
    }
}

impl FromFrames for (Pose<Base, Tcp>, BodyJacobian, Lu6) {
    fn single(model: &DhModel, tool0_from_tcp: &Pose<Tool0, Tcp>, q: &JointVector) -> Self {
        let (pose, jb) = <(Pose<Base, Tcp>, BodyJacobian)>::single(model, tool0_from_tcp, q);
        (pose, jb, jb.lu())
    }
    #[inline(always)]
    fn push_lanes<R: Real>(
        frames: &ChainUr<R>,
        axes: &[V3<R>; 3],
        origin_m: &V3<R>,
        n: usize,
        out: &mut Vec<Self>,
    ) {
        let columns = body_jacobian_r(frames, axes, *origin_m);
        let lus = Lu6::lanes(&columns);
        out.extend((0..n).map(|i| {
            let (pose, jb) = frame_lane(axes, origin_m, &columns, i);
            (pose, jb, lus.lane(i))
        }));
    }
}

impl FromFrames for (Pose<Base, Tcp>, BodyJacobian) {
    fn single(model: &DhModel, tool0_from_tcp: &Pose<Tool0, Tcp>, q: &JointVector) -> Self {
        jacobian::fk_with_body_jacobian(model, tool0_from_tcp, q)
    }
    #[inline(always)]
    fn push_lanes<R: Real>(
        frames: &ChainUr<R>,
        axes: &[V3<R>; 3],
        origin_m: &V3<R>,
        n: usize,
        out: &mut Vec<Self>,
    ) {
        let columns = body_jacobian_r(frames, axes, *origin_m);
        out.extend((0..n).map(|i| frame_lane(axes, origin_m, &columns, i)));
    }
}

/// Lane `i` of a block's TCP pose and `J_b` (`columns[c][r]`).
#[inline(always)]
fn frame_lane<R: Real>(
    axes: &[V3<R>; 3],
    origin_m: &V3<R>,
    columns: &[[R; 6]; 6],
    i: usize,
) -> (Pose<Base, Tcp>, BodyJacobian) {
    (
        pose_from_lanes(axes, origin_m, i),
        BodyJacobian(Mat6::from_fn(|r, c| columns[c][r].lanes()[i])),
    )
}

/// The batches over the frames ([`fk_batch`], [`jacobian_batch`], [`jacobian_lu_batch`],
/// [`body_points_batch`]): the UR layout block by block in SIMD lanes, any other table one by
/// one.
fn chain_batch<T: FromFrames>(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    q: &[JointVector],
) -> Vec<T> {
    let mut out = Vec::with_capacity(q.len());
    match model.structure() {
        Structure::Ur => Arch::new().dispatch(ChainBlocks {
            lengths: &UrLengths::of(model),
            tcp: &TcpParts::of(tool0_from_tcp),
            q,
            out: &mut out,
        }),
        Structure::General => out.extend(q.iter().map(|q| T::single(model, tool0_from_tcp, q))),
    }
    out
}

/// The frames of `q` into `out`, block by block.
struct ChainBlocks<'a, T> {
    lengths: &'a UrLengths,
    tcp: &'a TcpParts,
    q: &'a [JointVector],
    out: &'a mut Vec<T>,
}

impl<T: FromFrames> WithSimd for ChainBlocks<'_, T> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        for block in self.q.chunks(S::F64_LANES) {
            let frames = chain_ur_r(self.lengths, &load(simd, block));
            let (axes, origin_m) = frames.tcp(self.tcp);
            T::push_lanes(&frames, &axes, &origin_m, block.len(), self.out);
        }
    }
}

/// Every real solution of every TCP pose in `base_from_tcp`, as [`ik::ik_tcp`] finds them.
///
/// The hint of pose `i` (the joints a singular pose does not determine, see [`ik::ik_tool0`])
/// is `hints[i]`, or `hints[0]` when there are fewer hints than poses (one hint for all),
/// or all zeros when `hints` is empty.
///
/// ```
/// use urdraw_kin::{DhModel, JointVector, batch, fk, ik, model::tool0_from_pen};
///
/// let ur5 = DhModel::ur5();
/// let pen = tool0_from_pen();
/// let q: Vec<JointVector> = (1..10).map(|i| JointVector::repeat(0.3 * i as f64)).collect();
/// let goals = batch::fk_batch(&ur5, &pen, &q);
/// let solutions = batch::ik_batch(&ur5, &pen, &goals, &q);
/// for ((solutions, goal), q) in solutions.iter().zip(&goals).zip(&q) {
///     let alone = ik::ik_tcp(&ur5, &pen, goal, q);
///     assert_eq!(solutions.as_slice(), alone.as_slice());
/// }
/// ```
pub fn ik_batch(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    base_from_tcp: &[Pose<Base, Tcp>],
    hints: &[JointVector],
) -> Vec<IkSolutions> {
    let mut out = Vec::with_capacity(base_from_tcp.len());
    match model.structure() {
        Structure::Ur => Arch::new().dispatch(IkBlocks {
            lengths: &UrLengths::of(model),
            tcp_from_tool0: &tool0_from_tcp.inverse(),
            goals: base_from_tcp,
            hints,
            out: &mut out,
        }),
        Structure::General => out.extend(
            base_from_tcp
                .iter()
                .enumerate()
                .map(|(i, goal)| ik::ik_tcp(model, tool0_from_tcp, goal, &hint_of(hints, i))),
        ),
    }
    out
}

/// The hint of pose `i` (see [`ik_batch`]).
#[inline(always)]
fn hint_of(hints: &[JointVector], i: usize) -> JointVector {
    hints
        .get(i)
        .or(hints.first())
        .copied()
        .unwrap_or_else(JointVector::zeros)
}

/// The most lanes a block has (AVX-512's 8 `f64`).
const MAX_LANES: usize = 8;

/// IK of `goals` into `out`, block by block.
struct IkBlocks<'a> {
    lengths: &'a UrLengths,
    tcp_from_tool0: &'a Pose<Tcp, Tool0>,
    goals: &'a [Pose<Base, Tcp>],
    hints: &'a [JointVector],
    out: &'a mut Vec<IkSolutions>,
}

impl WithSimd for IkBlocks<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let width = S::F64_LANES.min(MAX_LANES);
        for (b, block) in self.goals.chunks(width).enumerate() {
            let zero = Wide::new(simd, 0.0);
            let mut flange = [Pose::<Base, Tool0>::identity(); MAX_LANES];
            let mut hints = [JointVector::zeros(); MAX_LANES];
            let mut goal = Goal {
                x6: V3::new(zero, zero, zero),
                y6: V3::new(zero, zero, zero),
                z6: V3::new(zero, zero, zero),
                p: V3::new(zero, zero, zero),
                hint_sin: [zero; 2],
                hint_cos: [zero; 2],
            };
            let mut hint_angles = [zero; 2];
            for i in 0..width {
                let Some(base_from_tcp) = block.get(i).or(block.last()) else {
                    break;
                };
                flange[i] = *base_from_tcp * *self.tcp_from_tool0;
                hints[i] = hint_of(self.hints, b * width + i);
                let r = flange[i].rotation_matrix();
                let t = flange[i].translation();
                for (axis, j) in [&mut goal.x6, &mut goal.y6, &mut goal.z6]
                    .into_iter()
                    .zip(0..)
                {
                    axis.x.lanes_mut()[i] = r[(0, j)];
                    axis.y.lanes_mut()[i] = r[(1, j)];
                    axis.z.lanes_mut()[i] = r[(2, j)];
                }
                goal.p.x.lanes_mut()[i] = t.x;
                goal.p.y.lanes_mut()[i] = t.y;
                goal.p.z.lanes_mut()[i] = t.z;
                hint_angles[0].lanes_mut()[i] = hints[i][0];
                hint_angles[1].lanes_mut()[i] = hints[i][5];
            }
            (goal.hint_sin, goal.hint_cos) = sin_cos_n(&hint_angles);
            let stages = closed_form_stages(self.lengths, &goal);
            for i in 0..block.len() {
                self.out.push(assemble(
                    self.lengths,
                    &flange[i],
                    &stages,
                    i,
                    &hints[i],
                    Reach::Exact,
                ));
            }
        }
    }
}

/// Block `q`'s joints as lanes; a short last block repeats its last configuration.
#[inline(always)]
fn load<S: Simd>(simd: S, block: &[JointVector]) -> [Wide<S>; 6] {
    let mut lanes = [Wide::new(simd, 0.0); 6];
    for i in 0..S::F64_LANES {
        if let Some(q) = block.get(i).or(block.last()) {
            for (j, lane) in lanes.iter_mut().enumerate() {
                lane.lanes_mut()[i] = q[j];
            }
        }
    }
    lanes
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use pulp::Simd;
    use rand::{Rng, SeedableRng, rngs::SmallRng};

    use super::*;
    use crate::model::tool0_from_pen;

    /// `Lu6::lanes` at every SIMD width this CPU has is `Lu6::new` lane by lane, bit for bit
    /// (its determinant, invertibility and solves), on random matrices and on the awkward
    /// ones: a zero column (a zero pivot), equal rows, exact ties for the pivot, NaN.
    #[test]
    fn factorisations_in_lanes_are_each_lanes_own() {
        use crate::lanes::Wide;
        let mut rng = SmallRng::seed_from_u64(6);
        let mut matrices: Vec<Mat6> = (0..61)
            .map(|_| Mat6::from_fn(|_, _| rng.random_range(-2.0..2.0)))
            .collect();
        let mut zero_column = matrices[0];
        zero_column.column_mut(2).fill(0.0);
        let mut equal_rows = matrices[1];
        let row = equal_rows.row(0).into_owned();
        equal_rows.row_mut(4).copy_from(&row);
        let ties = Mat6::from_fn(|r, c| if (r + c) % 2 == 0 { 1.0 } else { -1.0 });
        let mut nan = matrices[2];
        nan[(3, 1)] = f64::NAN;
        matrices.extend([zero_column, equal_rows, ties, nan, Mat6::zeros()]);
        let b = nalgebra::Vector6::from_fn(|_, _| rng.random_range(-1.0..1.0));
        fn check<S: Simd>(simd: S, matrices: &[Mat6], b: &nalgebra::Vector6<f64>, name: &str) {
            for block in matrices.chunks(S::F64_LANES) {
                let mut columns = [[Wide::new(simd, 0.0); 6]; 6];
                for (i, m) in block.iter().enumerate() {
                    for (c, column) in columns.iter_mut().enumerate() {
                        for (r, value) in column.iter_mut().enumerate() {
                            value.lanes_mut()[i] = m[(r, c)];
                        }
                    }
                }
                let lus = Lu6::lanes(&columns);
                for (i, m) in block.iter().enumerate() {
                    let (ours, alone) = (lus.lane(i), Lu6::new(m));
                    assert_eq!(ours.is_invertible(), alone.is_invertible(), "{name} {i}");
                    assert_eq!(ours.det().to_bits(), alone.det().to_bits(), "{name} {i}");
                    let bits = |x: Option<nalgebra::Vector6<f64>>| x.map(|x| x.map(f64::to_bits));
                    assert_eq!(bits(ours.solve(b)), bits(alone.solve(b)), "{name} {i}");
                }
            }
        }
        check(pulp::Scalar::new(), &matrices, &b, "scalar");
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(simd) = pulp::x86::V3::try_new() {
                check(simd, &matrices, &b, "AVX2");
            }
            if let Some(simd) = pulp::x86::V4::try_new() {
                check(simd, &matrices, &b, "AVX-512");
            }
        }
        // The awkward ones are what they are meant to be.
        assert!(!Lu6::new(&zero_column).is_invertible());
        assert!(Lu6::new(&nan).det().is_nan());
    }

    /// The dispatch picks only the widest SIMD this CPU has: each width it has is run here.
    #[test]
    fn every_simd_width_gives_the_single_calls_results() {
        let ur5 = DhModel::ur5();
        let pen = tool0_from_pen();
        let lengths = UrLengths::of(&ur5);
        let tcp = TcpParts::of(&pen);
        let mut rng = SmallRng::seed_from_u64(5);
        let q: Vec<JointVector> = (0..37)
            .map(|_| JointVector::from_fn(|_, _| rng.random_range(-4.0..4.0)))
            .collect();
        let goals: Vec<_> = q.iter().map(|q| fk::base_from_tcp(&ur5, &pen, q)).collect();
        let single_fk: Vec<_> = goals.iter().map(|p| p.to_matrix()).collect();
        let single_ik: Vec<_> = goals
            .iter()
            .zip(&q)
            .map(|(g, q)| ik::ik_tcp(&ur5, &pen, g, q))
            .collect();
        macro_rules! on {
            ($simd:expr, $name:literal) => {{
                let simd = $simd;
                let mut poses: Vec<Pose<Base, Tcp>> = Vec::new();
                Simd::vectorize(
                    simd,
                    ChainBlocks {
                        lengths: &lengths,
                        tcp: &tcp,
                        q: &q,
                        out: &mut poses,
                    },
                );
                let mut solutions = Vec::new();
                Simd::vectorize(
                    simd,
                    IkBlocks {
                        lengths: &lengths,
                        tcp_from_tool0: &pen.inverse(),
                        goals: &goals,
                        hints: &q,
                        out: &mut solutions,
                    },
                );
                let mut dets = Vec::new();
                Simd::vectorize(
                    simd,
                    DetBlocks {
                        lengths: &DetLengths::of(&ur5),
                        q: &q,
                        out: &mut dets,
                    },
                );
                for i in 0..q.len() {
                    assert_eq!(poses[i].to_matrix(), single_fk[i], "{} fk {i}", $name);
                    assert_eq!(
                        dets[i].to_bits(),
                        jacobian::det_body_jacobian(&ur5, &q[i]).to_bits(),
                        "{} det {i}",
                        $name
                    );
                    assert_eq!(
                        solutions[i].as_slice(),
                        single_ik[i].as_slice(),
                        "{} ik {i}",
                        $name
                    );
                }
            }};
        }
        on!(pulp::Scalar::new(), "scalar");
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(simd) = pulp::x86::V3::try_new() {
                on!(simd, "AVX2");
            }
            if let Some(simd) = pulp::x86::V4::try_new() {
                on!(simd, "AVX-512");
            }
        }
    }
}
