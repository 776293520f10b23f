//! Jacobians of any TCP, with their frames in their types (SPEC §1).
//!
//! Both map joint rates `q̇` (rad/s) to a twist `[v; w]` (m/s; rad/s), rows in the order
//! `vx, vy, vz, wx, wy, wz`:
//!
//! - [`BodyJacobian`] (`J_b`, Pinocchio's LOCAL, RTB's `jacobe`): the body twist of the TCP,
//!   expressed in the TCP frame, `[g⁻¹ġ]^∨`;
//! - [`SpatialJacobian`] (`J_s`, Pinocchio's WORLD): the spatial twist in `base`, `[ġ g⁻¹]^∨`.
//!   It does not depend on the TCP: its linear part is the velocity of the point of the moving
//!   body that is passing through the base origin.
//!
//! `J_b = Ad(g⁻¹)·J_s` with `g = T_base_tcp`, and `det J_b = det J_s` for every TCP.

use nalgebra::{SVD, Vector6};

use crate::fk::{Chain, ChainUr, TcpParts, chain, pose_from_lanes};
use crate::frame::{Base, Pose, Tcp, Tool0};
use crate::lanes::{Real, V3};
use crate::math::{JointVector, Mat6, Vec3, sin_cos_n};
use crate::model::{DhModel, Structure};
use crate::se3::{BodyTwist, SpatialTwist, Twist, adjoint};

/// `J_b`: joint rates → body twist of the TCP in the TCP frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyJacobian(pub Mat6);

/// `J_s`: joint rates → spatial twist in `base`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialJacobian(pub Mat6);

macro_rules! jacobian_measures {
    ($ty:ty) => {
        impl $ty {
            /// The determinant (the same for `J_b` and `J_s`, and for every TCP), from its
            /// [`Lu6`] (nalgebra's `determinant` is the same LU at twice the instructions).
            pub fn det(&self) -> f64 {
                Lu6::new(&self.0).det()
            }
            /// Yoshikawa's manipulability `sqrt(det(J Jᵀ))`, computed as `|det J|`, which it
            /// equals for this square Jacobian: the square root of the product would turn
            /// rounding near a singularity (det ~1e-19) into a spurious ~1e-10. Mixed units:
            /// rows are in m and rad.
            pub fn manipulability(&self) -> f64 {
                self.det().abs()
            }
            /// The smallest singular value (mixed units, as above).
            pub fn sigma_min(&self) -> f64 {
                SVD::new(self.0, false, false)
                    .singular_values
                    .iter()
                    .copied()
                    .fold(f64::INFINITY, f64::min)
            }
        }
    };
}
jacobian_measures!(BodyJacobian);
jacobian_measures!(SpatialJacobian);

impl BodyJacobian {
    /// Its LU factorisation, for the joint rates of a body twist: `self.lu().solve(&twist)`.
    #[inline]
    pub fn lu(&self) -> Lu6 {
        Lu6::new(&self.0)
    }

    /// The body twist produced by joint rates `qd_rad_per_s`.
    pub fn twist(&self, qd_rad_per_s: &JointVector) -> BodyTwist {
        BodyTwist(Twist::from_vector(&(self.0 * qd_rad_per_s)))
    }
    /// `J̇_b·q̇`: how fast the body twist of joint rates `qd_rad_per_s` changes when the joints
    /// move at those rates (the joint-space acceleration term of `V̇ = J_b·q̈ + J̇_b·q̇`).
    ///
    /// Closed form, from the columns alone: for a serial chain `∂J_i/∂q_j = [J_i, J_j]` for
    /// `j > i` and 0 otherwise (Murray, Li & Sastry, §3.4), so
    /// `J̇_b·q̇ = Σᵢ q̇ᵢ·[J_i, Σ_{j>i} q̇ⱼJ_j]` with `[(v₁, w₁), (v₂, w₂)] = (w₁×v₂ − w₂×v₁, w₁×w₂)`:
    /// five brackets, exact where a finite difference of `J_b` along `q̇` is not.
    pub fn dot_times(&self, qd_rad_per_s: &JointVector) -> Vector6<f64> {
        let j = &self.0;
        let column = |i: usize| {
            (
                Vec3::new(j[(0, i)], j[(1, i)], j[(2, i)]),
                Vec3::new(j[(3, i)], j[(4, i)], j[(5, i)]),
            )
        };
        let qd = qd_rad_per_s;
        // The suffix sum Σ_{j>i} q̇ⱼJ_j, from the last column back.
        let (v5, w5) = column(5);
        let (mut sum_v, mut sum_w) = (v5 * qd[5], w5 * qd[5]);
        let (mut out_v, mut out_w) = (Vec3::zeros(), Vec3::zeros());
        for i in (0..5).rev() {
            let (v, w) = column(i);
            out_v += (w.cross(&sum_v) - sum_w.cross(&v)) * qd[i];
            out_w += w.cross(&sum_w) * qd[i];
            sum_v += v * qd[i];
            sum_w += w * qd[i];
        }
        Vector6::new(out_v.x, out_v.y, out_v.z, out_w.x, out_w.y, out_w.z)
    }

    /// `J_s = Ad(g)·J_b` for `g = base_from_tcp`, the TCP pose this Jacobian was taken at.
    pub fn to_spatial(&self, base_from_tcp: &Pose<Base, Tcp>) -> SpatialJacobian {
        SpatialJacobian(adjoint(base_from_tcp.isometry()) * self.0)
    }
}

impl SpatialJacobian {
    /// The spatial twist produced by joint rates `qd_rad_per_s`.
    pub fn twist(&self, qd_rad_per_s: &JointVector) -> SpatialTwist {
        SpatialTwist(Twist::from_vector(&(self.0 * qd_rad_per_s)))
    }
    /// `J_b = Ad(g⁻¹)·J_s` for `g = base_from_tcp`.
    pub fn to_body(&self, base_from_tcp: &Pose<Base, Tcp>) -> BodyJacobian {
        BodyJacobian(adjoint(base_from_tcp.inverse().isometry()) * self.0)
    }
}

/// `J_s(q)` in `base`. Column `i` is the unit twist of joint `i+1`: `[−z_i × o_i; z_i]`.
pub fn spatial_jacobian(model: &DhModel, q: &JointVector) -> SpatialJacobian {
    let frames = chain(model, q);
    let mut j = Mat6::zeros();
    for i in 0..6 {
        let w = frames.z[i];
        let v = frames.origin_m[i].cross(&w);
        j.set_column(i, &Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z));
    }
    SpatialJacobian(j)
}

/// FK and `J_b` of the TCP in one pass: `(T_base_tcp(q), J_b(q))`.
///
/// Column `i` of `J_b` is `[Rᵀ(z_i × (p − o_i)); Rᵀ z_i]` with `(R, p)` the TCP pose in `base`.
///
/// ```
/// use urdraw_kin::{DhModel, JointVector, jacobian, model::tool0_from_pen};
///
/// let ur5 = DhModel::ur5();
/// let pen = tool0_from_pen();
/// let q = JointVector::from([0.3, -1.2, 1.4, -1.6, -1.5, 0.7]);
/// let (base_from_pen, jb) = jacobian::fk_with_body_jacobian(&ur5, &pen, &q);
/// // Twists are [v; w]: turning joint 6 alone spins the pen about tool0's z axis.
/// let mut qd = JointVector::zeros();
/// qd[5] = 1.0;
/// let twist = jb.twist(&qd).0;
/// assert!((twist.w - nalgebra::Vector3::z()).norm() < 1e-12);
/// // J_b = Ad(g⁻¹) J_s, and det J_b equals SPEC §2's closed form for tool0.
/// let js = jb.to_spatial(&base_from_pen);
/// assert!((js.to_body(&base_from_pen).0 - jb.0).norm() < 1e-12);
/// let jb_tool0 = jacobian::body_jacobian(&ur5, &urdraw_kin::Pose::identity(), &q);
/// assert!((jb_tool0.det() - jacobian::det_body_jacobian(&ur5, &q)).abs() < 1e-12);
/// ```
#[inline]
pub fn fk_with_body_jacobian(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    q: &JointVector,
) -> (Pose<Base, Tcp>, BodyJacobian) {
    if model.structure() == Structure::Ur {
        // The sines and cosines from the dispatched function (fused, as the batches'), the
        // frames and the Jacobian's products here (`ChainUr::of`).
        let frames = ChainUr::of(model, q);
        let (axes, origin_m) = frames.tcp(&TcpParts::of(tool0_from_tcp));
        let columns = body_jacobian_r(&frames, &axes, origin_m);
        return (
            pose_from_lanes(&axes, &origin_m, 0),
            BodyJacobian(Mat6::from_fn(|r, c| columns[c][r])),
        );
    }
    let frames = chain(model, q);
    let base_from_tcp = frames.base_from_tool0() * *tool0_from_tcp;
    (
        base_from_tcp,
        body_jacobian_from_chain(&frames, &base_from_tcp),
    )
}

/// The columns of `J_b` for the UR layout, `[Rᵀ(z_i × (p − o_i)); Rᵀ z_i]`, from the frames
/// and the TCP's axes (the columns of `R`) and origin `p`; for one configuration or a batch's
/// lanes.
#[inline(always)]
pub(crate) fn body_jacobian_r<R: Real>(
    frames: &ChainUr<R>,
    axes: &[V3<R>; 3],
    p: V3<R>,
) -> [[R; 6]; 6] {
    #[inline(always)]
    fn column<R: Real>(axes: &[V3<R>; 3], p: V3<R>, z: V3<R>, o: V3<R>) -> [R; 6] {
        let v = z.cross(p.sub(o));
        [
            axes[0].dot(v),
            axes[1].dot(v),
            axes[2].dot(v),
            axes[0].dot(z),
            axes[1].dot(z),
            axes[2].dot(z),
        ]
    }
    // Joint 1 turns about base z through the base origin: z × p = (−p_y, p_x, 0).
    let base = [
        axes[0].x * -p.y + axes[0].y * p.x,
        axes[1].x * -p.y + axes[1].y * p.x,
        axes[2].x * -p.y + axes[2].y * p.x,
        axes[0].z,
        axes[1].z,
        axes[2].z,
    ];
    let (z, o) = (&frames.z, &frames.origin_m);
    [
        base,
        column(axes, p, z[0], o[0]),
        column(axes, p, z[1], o[1]),
        column(axes, p, z[2], o[2]),
        column(axes, p, z[3], o[3]),
        column(axes, p, z[4], o[4]),
    ]
}

/// `J_b` of the TCP at `base_from_tcp`, from already computed frames.
pub fn body_jacobian_from_chain(frames: &Chain, base_from_tcp: &Pose<Base, Tcp>) -> BodyJacobian {
    let rt = base_from_tcp.rotation_matrix().transpose();
    let p = base_from_tcp.translation();
    let mut j = Mat6::zeros();
    for i in 0..6 {
        let z = frames.z[i];
        let v = rt * z.cross(&(p - frames.origin_m[i]));
        let w = rt * z;
        j.set_column(i, &Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z));
    }
    BodyJacobian(j)
}

/// `J_b(q)` of the TCP.
pub fn body_jacobian(
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    q: &JointVector,
) -> BodyJacobian {
    fk_with_body_jacobian(model, tool0_from_tcp, q).1
}

/// The closed form of `det J_b` for the UR layout (SPEC §2), with `L1 = |a2|`, `L2 = |a3|`,
/// `L4 = d5`:
///
/// `det J_b = −L1·L2·sin θ3·(L1 cos θ2 + L2 cos(θ2+θ3) − L4 sin(θ2+θ3+θ4))·sin θ5`.
///
/// It vanishes at the elbow (θ3 = 0, π), wrist (θ5 = 0, π) and shoulder singularities. For a
/// [`crate::Structure::General`] model it is the value for [`DhModel::nominal_ur`], an approximation;
/// use `body_jacobian(..).det()` when exactness matters there.
#[inline]
pub fn det_body_jacobian(model: &DhModel, q: &JointVector) -> f64 {
    // In the function `pulp` dispatches to, where `f64::mul_add` (the sines' fused steps,
    // as in the batches) is the CPU's instruction.
    struct One<'a> {
        model: &'a DhModel,
        q: &'a JointVector,
    }
    impl pulp::WithSimd for One<'_> {
        type Output = f64;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) -> f64 {
            let q = self.q;
            det_body_jacobian_r(
                &DetLengths::of(self.model),
                &[q[0], q[1], q[2], q[3], q[4], q[5]],
            )
        }
    }
    pulp::Arch::new().dispatch(One { model, q })
}

/// The lengths [`det_body_jacobian`] takes from a model.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DetLengths {
    l1: f64,
    l2: f64,
    l4: f64,
}

impl DetLengths {
    pub(crate) fn of(model: &DhModel) -> Self {
        Self {
            l1: model.a_m()[1].abs(),
            l2: model.a_m()[2].abs(),
            l4: model.d_m()[4],
        }
    }
}

/// [`det_body_jacobian`] of any [`Real`] (a batch's lanes: `crate::batch`), bit for bit.
#[inline(always)]
pub(crate) fn det_body_jacobian_r<R: Real>(lengths: &DetLengths, q: &[R; 6]) -> R {
    let DetLengths { l1, l2, l4 } = *lengths;
    // The five sines and cosines lane-wise (`math::sin_cos_n`: the planner asks at every
    // grid point, and the library's five calls were 3% of a plan), in six lanes (three SSE2
    // pairs: five took 580 instructions a call, six take 330).
    let q12 = q[1] + q[2];
    let (s, c) = sin_cos_n(&[q[1], q12, q12 + q[3], q[2], q[4], q[0].splat(0.0)]);
    // (IEEE products and sums commute exactly: `c·l` is `l·c`.)
    let shoulder = c[0] * l1 + c[1] * l2 - s[2] * l4;
    s[3] * (-l1 * l2) * shoulder * s[4]
}

/// [`Lu6`]s of a batch's lanes ([`Lu6::lanes`]).
#[derive(Clone, Copy)]
pub(crate) struct LuLanes<R: Real> {
    lu: [[R; 6]; 6],
    /// Each pivot row's original row, as a number.
    perm: [R; 6],
    inv_pivot: [R; 6],
    /// The masks as numbers (1 or 0), made where the SIMD code is: [`LuLanes::lane`] runs in
    /// the caller's `extend`, which is not, and a select there was a call to the intrinsic.
    singular: R,
    odd: R,
}

impl<R: Real> LuLanes<R> {
    /// Lane `i`'s factorisation.
    #[inline(always)]
    pub(crate) fn lane(&self, i: usize) -> Lu6 {
        let singular = self.singular.lanes()[i] != 0.0;
        let odd = self.odd.lanes()[i] != 0.0;
        Lu6 {
            lu: std::array::from_fn(|r| std::array::from_fn(|c| self.lu[r][c].lanes()[i])),
            // The row numbers are 0 to 5, exactly.
            perm: std::array::from_fn(|r| self.perm[r].lanes()[i] as usize),
            inv_pivot: std::array::from_fn(|r| self.inv_pivot[r].lanes()[i]),
            invertible: !singular,
            odd,
        }
    }
}

/// The LU factorisation, with partial pivoting, of a 6×6 matrix (a Jacobian), on the stack and
/// unrolled: what nalgebra's general `LU` computes, for the one size every joint-rate solve
/// has, in under half its instructions (783 against 1,700 for a factorisation and a solve;
/// the planner solves three systems at every grid point, the rate controllers one a tick).
///
/// The algorithm is the textbook one (Golub & Van Loan, Algorithm 3.4.1): at column `k` the
/// row with the largest `|a_ik|` at or below the diagonal becomes the pivot row, and the rows
/// below are eliminated. A zero pivot leaves its column as it is; [`Lu6::solve`] then returns
/// `None`, as nalgebra's does for a singular matrix.
#[derive(Clone, Copy, Debug)]
pub struct Lu6 {
    /// `L` below the diagonal (its unit diagonal implied), `U` on and above it, rows in pivot
    /// order.
    lu: [[f64; 6]; 6],
    /// The original row of each pivot row.
    perm: [usize; 6],
    /// `1/U_kk`: the solve multiplies (its six dependent divisions were nearly half its time).
    inv_pivot: [f64; 6],
    /// No pivot is zero.
    invertible: bool,
    /// An odd number of row swaps.
    odd: bool,
}

impl Lu6 {
    /// Factorises `m`.
    #[inline]
    pub fn new(m: &Mat6) -> Self {
        // Filled in place (a local array moved in was a copy of its 288 bytes).
        let mut lu = Self {
            lu: [[0.0; 6]; 6],
            perm: [0, 1, 2, 3, 4, 5],
            inv_pivot: [0.0; 6],
            invertible: true,
            odd: false,
        };
        for (r, row) in lu.lu.iter_mut().enumerate() {
            for (c, value) in row.iter_mut().enumerate() {
                *value = m[(r, c)];
            }
        }
        // One column at a time, each a constant: the loops unroll.
        lu.eliminate::<0>();
        lu.eliminate::<1>();
        lu.eliminate::<2>();
        lu.eliminate::<3>();
        lu.eliminate::<4>();
        lu.eliminate::<5>();
        lu
    }

    /// Column `K`: the pivot row chosen and swapped up, the rows below eliminated.
    #[inline(always)]
    fn eliminate<const K: usize>(&mut self) {
        let lu = &mut self.lu;
        let mut p = K;
        for r in K + 1..6 {
            if lu[r][K].abs() > lu[p][K].abs() {
                p = r;
            }
        }
        lu.swap(K, p);
        self.perm.swap(K, p);
        self.odd ^= p != K;
        let pivot = lu[K][K];
        if pivot == 0.0 {
            self.invertible = false;
            return;
        }
        let inv = 1.0 / pivot;
        self.inv_pivot[K] = inv;
        let row_k = lu[K];
        for row in lu.iter_mut().skip(K + 1) {
            let f = row[K] * inv;
            row[K] = f;
            for c in K + 1..6 {
                row[c] -= f * row_k[c];
            }
        }
    }

    /// [`Lu6::new`] of every lane of `columns` (`columns[c][r]`, a batch's Jacobians side by
    /// side) at once: the same steps lane by lane, the pivot rows chosen and swapped by
    /// selects, so each lane's factorisation is bit for bit its own `Lu6::new`. A lane with a
    /// zero pivot skips that column's elimination, as `Lu6::new` does.
    #[inline(always)]
    pub(crate) fn lanes<R: Real>(columns: &[[R; 6]; 6]) -> LuLanes<R> {
        let zero = columns[0][0].splat(0.0);
        let no = zero.lt(zero);
        let mut lu = [[zero; 6]; 6];
        for (r, row) in lu.iter_mut().enumerate() {
            for (c, value) in row.iter_mut().enumerate() {
                *value = columns[c][r];
            }
        }
        let mut perm: [R; 6] = std::array::from_fn(|r| zero.splat(r as f64));
        let mut inv_pivot = [zero; 6];
        let mut singular = no;
        let mut odd = no;
        for k in 0..6 {
            // The pivot row: the first of the largest |a_rk| at or below the diagonal.
            let mut best = lu[k][k].abs();
            let mut pivot_row = lu[k];
            let mut pivot_perm = perm[k];
            let mut at = zero.splat(k as f64);
            for r in k + 1..6 {
                let take = lu[r][k].abs().gt(best);
                best = R::select(take, lu[r][k].abs(), best);
                for (value, &candidate) in pivot_row.iter_mut().zip(&lu[r]) {
                    *value = R::select(take, candidate, *value);
                }
                pivot_perm = R::select(take, perm[r], pivot_perm);
                at = R::select(take, zero.splat(r as f64), at);
            }
            // Row k goes where the pivot row was.
            let row_was_k = lu[k];
            for r in k + 1..6 {
                let here = at.eq(zero.splat(r as f64));
                for (value, &was_k) in lu[r].iter_mut().zip(&row_was_k) {
                    *value = R::select(here, was_k, *value);
                }
                perm[r] = R::select(here, perm[k], perm[r]);
            }
            let swapped = !at.eq(zero.splat(k as f64));
            odd = (odd & !swapped) | (!odd & swapped);
            lu[k] = pivot_row;
            perm[k] = pivot_perm;
            let pivot = lu[k][k];
            let zero_pivot = pivot.eq(zero);
            singular = singular | zero_pivot;
            let inv = zero.splat(1.0) / pivot;
            inv_pivot[k] = R::select(zero_pivot, inv_pivot[k], inv);
            let row_k = lu[k];
            for row in lu.iter_mut().skip(k + 1) {
                let f = row[k] * inv;
                row[k] = R::select(zero_pivot, row[k], f);
                for c in k + 1..6 {
                    row[c] = R::select(zero_pivot, row[c], row[c] - f * row_k[c]);
                }
            }
        }
        let one = zero.splat(1.0);
        LuLanes {
            lu,
            perm,
            inv_pivot,
            singular: R::select(singular, one, zero),
            odd: R::select(odd, one, zero),
        }
    }

    /// Whether the matrix is invertible (no pivot is zero).
    pub fn is_invertible(&self) -> bool {
        self.invertible
    }

    /// The determinant of the matrix: the product of the pivots, its sign flipped by each row
    /// swap; exactly 0 where a pivot is.
    #[inline]
    pub fn det(&self) -> f64 {
        let lu = &self.lu;
        let product = lu[0][0] * lu[1][1] * lu[2][2] * lu[3][3] * lu[4][4] * lu[5][5];
        if self.odd { -product } else { product }
    }

    /// `x` with `m·x = b`, or `None` where `m` is singular.
    #[inline]
    pub fn solve(&self, b: &Vector6<f64>) -> Option<Vector6<f64>> {
        if !self.invertible {
            return None;
        }
        let lu = &self.lu;
        // L·y = P·b, then U·x = y; written out, every index a constant.
        let y0 = b[self.perm[0]];
        let y1 = b[self.perm[1]] - lu[1][0] * y0;
        let y2 = b[self.perm[2]] - lu[2][0] * y0 - lu[2][1] * y1;
        let y3 = b[self.perm[3]] - lu[3][0] * y0 - lu[3][1] * y1 - lu[3][2] * y2;
        let y4 = b[self.perm[4]] - lu[4][0] * y0 - lu[4][1] * y1 - lu[4][2] * y2 - lu[4][3] * y3;
        let y5 = b[self.perm[5]]
            - lu[5][0] * y0
            - lu[5][1] * y1
            - lu[5][2] * y2
            - lu[5][3] * y3
            - lu[5][4] * y4;
        let d = &self.inv_pivot;
        let x5 = y5 * d[5];
        let x4 = (y4 - lu[4][5] * x5) * d[4];
        let x3 = (y3 - lu[3][4] * x4 - lu[3][5] * x5) * d[3];
        let x2 = (y2 - lu[2][3] * x3 - lu[2][4] * x4 - lu[2][5] * x5) * d[2];
        let x1 = (y1 - lu[1][2] * x2 - lu[1][3] * x3 - lu[1][4] * x4 - lu[1][5] * x5) * d[1];
        let x0 =
            (y0 - lu[0][1] * x1 - lu[0][2] * x2 - lu[0][3] * x3 - lu[0][4] * x4 - lu[0][5] * x5)
                * d[0];
        Some(Vector6::new(x0, x1, x2, x3, x4, x5))
    }
}
