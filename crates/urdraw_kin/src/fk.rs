//! Forward kinematics: `T_base_tool0(q)`, any TCP, and every joint frame's origin.
//!
//! For the UR layout ([`Structure::Ur`]) the frames are written out in closed form from six
//! sine/cosine pairs (`q1`, `q2`, `q2+q3`, `q2+q3+q4`, `q5`, `q6`): no 4×4 products. The
//! single FK computes the six pairs in the widest SIMD the CPU has (`pulp`'s run-time
//! dispatch: one AVX-512 register, two AVX2 ones, else one by one), bit for bit what every
//! other build and the batches compute. Any other
//! D-H table goes through the general chain `R_i = R_{i−1}·Rz(θ_i)·Rx(α_i)`,
//! `o_i = o_{i−1} + d_i·z_{i−1} + a_i·x_i`.

use nalgebra::{IsometryMatrix3, Rotation3, Translation3};
use pulp::{Arch, Simd, WithSimd};

use crate::frame::{Base, Point, Pose, Tcp, Tool0};
use crate::lanes::{Real, V3, Wide};
use crate::math::{JointVector, Mat3, Vec3, sin_cos, sin_cos_n};
use crate::model::{DhModel, Structure};

/// Every D-H frame of a configuration, in `base`: the data that FK, the Jacobians and the
/// safety checks share.
#[derive(Clone, Copy, Debug)]
pub struct Chain {
    /// `z_{i}` for `i = 0..6`: joint `i+1` turns about `z[i]` (unit vectors in `base`).
    pub z: [Vec3; 6],
    /// `o_{i}` for `i = 0..=6`: the origin of D-H frame `i` in `base`, metres (`o[0]` is the
    /// base origin, `o[6]` the flange).
    pub origin_m: [Vec3; 7],
    /// The flange's rotation in `base` (columns: tool0's axes).
    pub rotation_tool0: Mat3,
}

impl Chain {
    /// The flange pose.
    pub fn base_from_tool0(&self) -> Pose<Base, Tool0> {
        Pose::from_isometry(IsometryMatrix3::from_parts(
            Translation3::from(self.origin_m[6]),
            Rotation3::from_matrix_unchecked(self.rotation_tool0),
        ))
    }

    /// The origins of D-H frames 1..=6 (the joint frames the safety checks use), in `base`.
    pub fn joint_origins(&self) -> [Point<Base>; 6] {
        std::array::from_fn(|i| Point::new(self.origin_m[i + 1]))
    }
}

/// All D-H frames of configuration `q` (rad).
#[inline]
pub fn chain(model: &DhModel, q: &JointVector) -> Chain {
    match model.structure() {
        Structure::Ur => chain_ur(model, q),
        Structure::General => chain_general(model, q),
    }
}

/// `T_base_tool0(q)`: the flange pose in `base` (SPEC §2).
#[inline]
pub fn base_from_tool0(model: &DhModel, q: &JointVector) -> Pose<Base, Tool0> {
    match model.structure() {
        Structure::Ur => ChainUr::with(model, q, |frames| {
            pose_from_lanes(&frames.axes, &frames.origin_m[5], 0)
        }),
        Structure::General => chain_general(model, q).base_from_tool0(),
    }
}

/// `T_base_tcp(q) = T_base_tool0(q) · T_tool0_tcp`.
///
/// ```
/// use urdraw_kin::{DhModel, JointVector, fk, model::tool0_from_pen};
///
/// let ur5 = DhModel::ur5();
/// // Home (all zeros): the arm stretched along base −x, the flange at the D-H offsets.
/// let base_from_tool0 = fk::base_from_tool0(&ur5, &JointVector::zeros());
/// let p = base_from_tool0.translation();
/// assert!((p.x - (-0.425 - 0.39225)).abs() < 1e-12);
/// assert!((p.y - (-0.10915 - 0.0823)).abs() < 1e-12);
/// assert!((p.z - (0.089159 - 0.09465)).abs() < 1e-12);
/// // The pen tip is 12.228 cm along tool0's z and 4.9 cm along its −y.
/// let base_from_pen = fk::base_from_tcp(&ur5, &tool0_from_pen(), &JointVector::zeros());
/// let d = base_from_pen.translation() - p;
/// assert!((d.norm() - (0.049f64.hypot(0.12228))).abs() < 1e-12);
/// ```
#[inline]
pub fn base_from_tcp(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    q: &JointVector,
) -> Pose<Base, Tcp> {
    match model.structure() {
        Structure::Ur => {
            let tcp = TcpParts::of(tool0_from_tcp);
            ChainUr::with(model, q, |frames| {
                let (axes, origin_m) = frames.tcp(&tcp);
                pose_from_lanes(&axes, &origin_m, 0)
            })
        }
        Structure::General => base_from_tool0(model, q) * *tool0_from_tcp,
    }
}

/// The origins of D-H frames 1..=6 in `base`, metres.
pub fn joint_origins(model: &DhModel, q: &JointVector) -> [Point<Base>; 6] {
    chain(model, q).joint_origins()
}

/// Where the arm's bodies are at one configuration, in `base`: the origins of D-H frames
/// 1..=6 (the joints the safety checks put their spheres on) and the TCP.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPoints {
    /// The origins of D-H frames 1..=6.
    pub joint_origins: [Point<Base>; 6],
    /// The TCP's origin.
    pub tcp: Point<Base>,
}

/// The [`BodyPoints`] of configuration `q` (rad): for the UR layout from the kernel that FK
/// and the batches share, so that [`crate::batch::body_points_batch`] equals it bit for bit.
pub fn body_points(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    q: &JointVector,
) -> BodyPoints {
    match model.structure() {
        Structure::Ur => {
            let tcp = TcpParts::of(tool0_from_tcp);
            ChainUr::with(model, q, |frames| {
                let (_, tcp_m) = frames.tcp(&tcp);
                frames.body_points(&tcp_m, 0)
            })
        }
        Structure::General => {
            let chain = chain_general(model, q);
            BodyPoints {
                joint_origins: chain.joint_origins(),
                tcp: (chain.base_from_tool0() * *tool0_from_tcp).origin(),
            }
        }
    }
}

/// The UR layout's lengths (metres): `a2`, `a3`, `d1`, `d4`, `d5`, `d6`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct UrLengths {
    pub a2: f64,
    pub a3: f64,
    pub d1: f64,
    pub d4: f64,
    pub d5: f64,
    pub d6: f64,
}

impl UrLengths {
    pub(crate) fn of(model: &DhModel) -> Self {
        let (a, d) = (model.a_m(), model.d_m());
        Self {
            a2: a[1],
            a3: a[2],
            d1: d[0],
            d4: d[3],
            d5: d[4],
            d6: d[5],
        }
    }
}

/// [`Chain`] of the UR layout, in the kernels' numbers (`crate::lanes`): `z[0]` is base z and
/// `origin_m[0]` the base origin for every lane, so they are not stored.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ChainUr<R> {
    /// `z_1..z_5` (`z[0]` of [`Chain`] is base z).
    pub z: [V3<R>; 5],
    /// `o_1..o_6`.
    pub origin_m: [V3<R>; 6],
    /// tool0's axes in `base`: `x6`, `y6`, `z6`.
    pub axes: [V3<R>; 3],
}

/// The UR layout's frames in closed form, for one configuration or a batch's lanes.
#[inline(always)]
pub(crate) fn chain_ur_r<R: Real>(l: &UrLengths, q: &[R; 6]) -> ChainUr<R> {
    let (s, c) = sin_cos_n(&ur_angles(q));
    chain_ur_from_sin_cos(l, &s, &c)
}

/// The six angles whose sines and cosines the UR layout's frames take: `q1`, `q2`, `q2+q3`,
/// `(q2+q3)+q4`, `q5`, `q6` (the sums in that order, on every path).
#[inline(always)]
fn ur_angles<R: Real>(q: &[R; 6]) -> [R; 6] {
    let q23 = q[1] + q[2];
    [q[0], q[1], q23, q23 + q[3], q[4], q[5]]
}

/// [`chain_ur_r`] from the sines and cosines of `q1`, `q2`, `q2+q3`, `q2+q3+q4`, `q5`, `q6`.
#[inline(always)]
fn chain_ur_from_sin_cos<R: Real>(l: &UrLengths, s: &[R; 6], c: &[R; 6]) -> ChainUr<R> {
    let [s1, s2, s23, s234, s5, s6] = *s;
    let [c1, c2, c23, c234, c5, c6] = *c;
    let zero = s1.splat(0.0);

    // Frames 1..3 turn about the same horizontal axis y4 = (s1, −c1, 0).
    let z1 = V3::new(s1, -c1, zero);
    let x2 = V3::new(c1 * c2, s1 * c2, s2);
    let x3 = V3::new(c1 * c23, s1 * c23, s23);
    let x4 = V3::new(c1 * c234, s1 * c234, s234);
    let z4 = V3::new(c1 * s234, s1 * s234, -c234);
    let y4 = z1;
    // Frame 5: x5 = c5·x4 + s5·y4, y5 = −z4, z5 = −s5·x4 + c5·y4.
    let x5 = x4.scale(c5).add(y4.scale(s5));
    let y5 = z4.neg();
    let z5 = y4.scale(c5).sub(x4.scale(s5));
    // Frame 6: x6 = c6·x5 + s6·y5, y6 = −s6·x5 + c6·y5, z6 = z5.
    let x6 = x5.scale(c6).add(y5.scale(s6));
    let y6 = y5.scale(c6).sub(x5.scale(s6));

    let o1 = V3::new(zero, zero, zero.splat(l.d1));
    let o2 = o1.add(x2.scale_f(l.a2));
    let o3 = o2.add(x3.scale_f(l.a3));
    let o4 = o3.add(z1.scale_f(l.d4));
    let o5 = o4.add(z4.scale_f(l.d5));
    let o6 = o5.add(z5.scale_f(l.d6));
    ChainUr {
        z: [z1, z1, z1, z4, z5],
        origin_m: [o1, o2, o3, o4, o5, o6],
        axes: [x6, y6, z5],
    }
}

impl ChainUr<f64> {
    /// The frames of one configuration `q` (rad) of a UR-layout model, built where the caller
    /// is from the sines and cosines of the dispatched function ([`sin_cos_one`]): for FK +
    /// `J_b`, whose products built for AVX-512 in the dispatched function took 12% longer,
    /// and with the whole frames handed back 6% longer (alternating builds).
    #[inline(always)]
    pub(crate) fn of(model: &DhModel, q: &JointVector) -> Self {
        struct SinCos<'a> {
            q: &'a JointVector,
        }
        impl WithSimd for SinCos<'_> {
            type Output = ([f64; 6], [f64; 6]);
            #[inline(always)]
            fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
                sin_cos_one(simd, self.q)
            }
        }
        let (s, c) = Arch::new().dispatch(SinCos { q });
        chain_ur_from_sin_cos(&UrLengths::of(model), &s, &c)
    }

    /// The frames of one configuration `q` (rad) of a UR-layout model, handed to `then`: both
    /// run in the function `pulp` dispatched to for this CPU ([`chain_ur_one`]).
    #[inline(always)]
    pub(crate) fn with<T>(model: &DhModel, q: &JointVector, then: impl FnOnce(&Self) -> T) -> T {
        struct One<'a, F> {
            model: &'a DhModel,
            q: &'a JointVector,
            then: F,
        }
        impl<T, F: FnOnce(&ChainUr<f64>) -> T> WithSimd for One<'_, F> {
            type Output = T;
            #[inline(always)]
            fn with_simd<S: Simd>(self, simd: S) -> T {
                let lengths = UrLengths::of(self.model);
                (self.then)(&chain_ur_one(simd, &lengths, self.q))
            }
        }
        Arch::new().dispatch(One { model, q, then })
    }
}

/// [`chain_ur_r`] of one configuration, its six sines and cosines computed side by side in
/// `simd`'s registers: one AVX-512 register holds the six angles, two AVX2 registers do. Built
/// for baseline x86-64 instead, LLVM packs them into three SSE2 pairs, and built for AVX2 it
/// stores the two sums `q2+q3` and `q2+q3+q4` and loads them back as part of a vector, a load
/// the CPU cannot forward from those stores (a third slower than SSE2). Here the angles are
/// loaded from `q` as they are and the two sums, made in scalar registers meanwhile, are
/// broadcast into their lanes (7% faster than making them in the vector by a lane rotation and
/// two dependent additions); every operation is the one [`chain_ur_r`] does, so the frames
/// are the same to the bit.
#[inline(always)]
fn chain_ur_one<S: Simd>(simd: S, l: &UrLengths, q: &JointVector) -> ChainUr<f64> {
    let (s, c) = sin_cos_one(simd, q);
    chain_ur_from_sin_cos(l, &s, &c)
}

/// The six sines and cosines of [`chain_ur_one`] (`q1`, `q2`, `q2+q3`, `q2+q3+q4`, `q5`,
/// `q6`).
#[inline(always)]
fn sin_cos_one<S: Simd>(simd: S, q: &JointVector) -> ([f64; 6], [f64; 6]) {
    let q = q.as_slice();
    let q23 = q[1] + q[2];
    if S::F64_LANES >= 6 {
        // [q1, q2, q3, q4, q5, q6, 0, …] → lane 2 q2+q3, lane 3 (q2+q3)+q4.
        let angles = Wide::load(simd, q).set_lane(2, q23).set_lane(3, q23 + q[3]);
        let ([s], [c]) = sin_cos_n(&[angles]);
        (
            first_six(s.lanes(), s.lanes()),
            first_six(c.lanes(), c.lanes()),
        )
    } else if S::F64_LANES == 4 {
        let q1234 = Wide::load(simd, &q[..4])
            .set_lane(2, q23)
            .set_lane(3, q23 + q[3]);
        let (s, c) = sin_cos_n(&[q1234, Wide::load(simd, &q[4..])]);
        (
            first_six(s[0].lanes(), s[1].lanes()),
            first_six(c[0].lanes(), c[1].lanes()),
        )
    } else {
        sin_cos_n(&ur_angles(&std::array::from_fn(|i| q[i])))
    }
}

/// The first six of the lanes of `a` and then `b` (the six angles' order).
#[inline(always)]
fn first_six(a: &[f64], b: &[f64]) -> [f64; 6] {
    let n = a.len().min(6);
    std::array::from_fn(|i| if i < n { a[i] } else { b[i - n] })
}

impl<R: Real> ChainUr<R> {
    /// Lane `i` as a [`Chain`].
    #[inline(always)]
    pub(crate) fn lane(&self, i: usize) -> Chain {
        let mut z = [Vec3::z(); 6];
        let mut origin_m = [Vec3::zeros(); 7];
        for k in 0..5 {
            z[k + 1] = self.z[k].lane(i);
        }
        for k in 0..6 {
            origin_m[k + 1] = self.origin_m[k].lane(i);
        }
        let [x, y, z6] = &self.axes;
        Chain {
            z,
            origin_m,
            rotation_tool0: Mat3::from_columns(&[x.lane(i), y.lane(i), z6.lane(i)]),
        }
    }

    /// Lane `i`'s [`BodyPoints`], the TCP at `tcp_m` (from [`ChainUr::tcp`]).
    #[inline(always)]
    pub(crate) fn body_points(&self, tcp_m: &V3<R>, i: usize) -> BodyPoints {
        BodyPoints {
            joint_origins: std::array::from_fn(|k| Point::new(self.origin_m[k].lane(i))),
            tcp: Point::new(tcp_m.lane(i)),
        }
    }

    /// The TCP's pose: its axes (the columns of `R6·R_tcp`) and its origin `o6 + R6·t_tcp`.
    #[inline(always)]
    pub(crate) fn tcp(&self, tool0_from_tcp: &TcpParts) -> ([V3<R>; 3], V3<R>) {
        if tool0_from_tcp.identity {
            // T·I = T: no arithmetic (which would turn some −0 into +0 and nothing else).
            return (self.axes, self.origin_m[5]);
        }
        let [x6, y6, z6] = self.axes;
        #[inline(always)]
        fn apply<R: Real>(x6: V3<R>, y6: V3<R>, z6: V3<R>, v: &Vec3) -> V3<R> {
            x6.scale_f(v.x).add(y6.scale_f(v.y)).add(z6.scale_f(v.z))
        }
        let a = &tool0_from_tcp.axes;
        (
            [
                apply(x6, y6, z6, &a[0]),
                apply(x6, y6, z6, &a[1]),
                apply(x6, y6, z6, &a[2]),
            ],
            self.origin_m[5].add(apply(x6, y6, z6, &tool0_from_tcp.origin_m)),
        )
    }
}

/// `T_tool0_tcp` as the kernels use it: its axes and origin in tool0.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TcpParts {
    pub axes: [Vec3; 3],
    pub origin_m: Vec3,
    /// The TCP is the flange (exactly): [`ChainUr::tcp`] returns tool0's frame as it is.
    pub identity: bool,
}

impl TcpParts {
    pub(crate) fn of(tool0_from_tcp: &Pose<Tool0, Tcp>) -> Self {
        let r = tool0_from_tcp.rotation_matrix();
        let origin_m = tool0_from_tcp.translation();
        Self {
            axes: [
                r.column(0).into_owned(),
                r.column(1).into_owned(),
                r.column(2).into_owned(),
            ],
            origin_m,
            identity: *r == Mat3::identity() && origin_m == Vec3::zeros(),
        }
    }
}

/// Lane `i` of a pose given by its axes and origin.
#[inline(always)]
pub(crate) fn pose_from_lanes<R: Real, A: crate::frame::Frame, B: crate::frame::Frame>(
    axes: &[V3<R>; 3],
    origin_m: &V3<R>,
    i: usize,
) -> Pose<A, B> {
    pose_from_parts(
        [axes[0].lane(i), axes[1].lane(i), axes[2].lane(i)],
        origin_m.lane(i),
    )
}

/// A pose from its axes (the rotation's columns) and origin.
#[inline]
pub(crate) fn pose_from_parts<A: crate::frame::Frame, B: crate::frame::Frame>(
    axes: [Vec3; 3],
    origin_m: Vec3,
) -> Pose<A, B> {
    Pose::from_isometry(IsometryMatrix3::from_parts(
        Translation3::from(origin_m),
        Rotation3::from_matrix_unchecked(Mat3::from_columns(&axes)),
    ))
}

fn chain_ur(model: &DhModel, q: &JointVector) -> Chain {
    ChainUr::with(model, q, |frames| frames.lane(0))
}

fn chain_general(model: &DhModel, q: &JointVector) -> Chain {
    let mut r = Mat3::identity();
    let mut o = Vec3::zeros();
    let mut z = [Vec3::z(); 6];
    let mut origin_m = [Vec3::zeros(); 7];
    for i in 0..6 {
        z[i] = r.column(2).into_owned();
        let (s, c) = sin_cos(q[i] + model.theta_offset_rad()[i]);
        let (sa, ca) = sin_cos(model.alpha_rad()[i]);
        let local = Mat3::new(c, -s * ca, s * sa, s, c * ca, -c * sa, 0.0, sa, ca);
        let z_prev = z[i];
        r *= local;
        o += z_prev * model.d_m()[i] + r.column(0) * model.a_m()[i];
        origin_m[i + 1] = o;
    }
    Chain {
        z,
        origin_m,
        rotation_tool0: r,
    }
}

/// One standard D-H matrix `A_i` (SPEC §2), as a plain 4×4 product of the textbook formula.
/// Slow; for tests and cross-checks.
pub fn dh_matrix(theta_rad: f64, d_m: f64, a_m: f64, alpha_rad: f64) -> nalgebra::Matrix4<f64> {
    let (s, c) = theta_rad.sin_cos();
    let (sa, ca) = alpha_rad.sin_cos();
    nalgebra::Matrix4::new(
        c,
        -s * ca,
        s * sa,
        a_m * c,
        s,
        c * ca,
        -c * sa,
        a_m * s,
        0.0,
        sa,
        ca,
        d_m,
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng, rngs::SmallRng};

    use super::*;

    /// Every number of the frames, as bits; every NaN as one (Rust leaves a NaN's sign and
    /// payload to the instructions LLVM picks).
    fn bits(frames: &ChainUr<f64>) -> Vec<u64> {
        let bits = |x: f64| if x.is_nan() { f64::NAN } else { x }.to_bits();
        let vectors = frames.z.iter().chain(&frames.origin_m).chain(&frames.axes);
        vectors
            .flat_map(|v| [bits(v.x), bits(v.y), bits(v.z)])
            .collect()
    }

    /// The dispatch runs only the widest SIMD this CPU has: [`chain_ur_one`] at each width it
    /// has equals [`chain_ur_r`] built for baseline x86-64, bit for bit, on random angles and
    /// on the ones its lanes treat apart (signed zeros, NaN, the huge ones std redoes).
    #[test]
    fn one_configuration_at_every_simd_width_is_the_baseline_chain() {
        let ur5 = DhModel::ur5();
        let lengths = UrLengths::of(&ur5);
        let mut rng = SmallRng::seed_from_u64(24);
        let mut qs: Vec<JointVector> = (0..500)
            .map(|_| JointVector::from_fn(|_, _| rng.random_range(-7.0..7.0)))
            .collect();
        let special = [-0.0, 0.0, f64::NAN, f64::INFINITY, 3.0e5, -1.0e300, 1e-310];
        for (i, &v) in special.iter().enumerate() {
            for j in 0..6 {
                let mut q = qs[i * 6 + j];
                q[j] = v;
                qs.push(q);
            }
        }
        qs.push(JointVector::from_element(-0.0));
        let check = |simd: &dyn Fn(&JointVector) -> ChainUr<f64>, name: &str| {
            for (k, q) in qs.iter().enumerate() {
                let want = chain_ur_r(&lengths, &(*q).into());
                assert_eq!(
                    bits(&simd(q)),
                    bits(&want),
                    "{name}: configuration {k}: {q:?}"
                );
            }
        };
        check(
            &|q| chain_ur_one(pulp::Scalar::new(), &lengths, q),
            "scalar",
        );
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(simd) = pulp::x86::V3::try_new() {
                check(
                    &|q| simd.vectorize(|| chain_ur_one(simd, &lengths, q)),
                    "AVX2",
                );
            }
            if let Some(simd) = pulp::x86::V4::try_new() {
                check(
                    &|q| simd.vectorize(|| chain_ur_one(simd, &lengths, q)),
                    "AVX-512",
                );
            }
        }
        // And the dispatched single calls use it.
        for q in &qs {
            let want = chain_ur_r(&lengths, &(*q).into());
            assert_eq!(bits(&ChainUr::with(&ur5, q, |f| *f)), bits(&want));
        }
    }
}
