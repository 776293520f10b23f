//! One kinematics kernel for one configuration and for a batch of them.
//!
//! The closed-form FK, Jacobian and IK are written once, generic over [`Real`]: a number that
//! is either one `f64` (the single calls) or [`Wide`], a SIMD register's worth of
//! configurations side by side (the batch calls in `crate::batch`, structure of arrays).
//! Every operation on `Wide` is the same IEEE operation lane by lane, and Rust never fuses or
//! reorders floating-point arithmetic, so a batch's results are bit for bit those of the
//! single calls. The fused operations are the same on both: [`Real::sub_exact_product`] where
//! the product is exact (so it rounds where the multiply and the subtraction would), and
//! [`Real::mul_add`] in the kernels' sines and cosines, which every single call that uses them
//! runs where the CPU's FMA is compiled in (`crate::math::sin_cos_n`).
//! Data-dependent branches are selects: both sides are computed and each lane takes its own
//! (`f64::max`, `clamp` and the comparisons keep `f64`'s NaN rules).
//!
//! `Wide` is `pulp`'s explicit SIMD: each operation is one AVX2 or AVX-512 instruction inside
//! the function `pulp` dispatches to for the CPU at run time. Plain loops over `[f64; 8]`
//! arrays were tried first, compiled for AVX2 and AVX-512 by `multiversion`: LLVM's SLP
//! vectoriser packed them into shuffles and blends, and a batch FK took 51–150 ns a
//! configuration, slower than the single call.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use pulp::{Simd, bytemuck};

/// A number the kernels compute with: one `f64`, or several side by side.
pub(crate) trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
{
    /// The per-lane truth values of a comparison.
    type Mask: Copy
        + BitAnd<Output = Self::Mask>
        + BitOr<Output = Self::Mask>
        + Not<Output = Self::Mask>;
    /// Every lane `v`, of the same kind as `self` (for SIMD values, on the same CPU token).
    fn splat(self, v: f64) -> Self;
    /// `|x|`.
    fn abs(self) -> Self;
    /// `√x`.
    fn sqrt(self) -> Self;
    /// `f64::max`, lane by lane.
    fn max(self, other: Self) -> Self;
    /// `f64::clamp`, lane by lane.
    fn clamp(self, lo: f64, hi: f64) -> Self;
    /// `self < other`.
    fn lt(self, other: Self) -> Self::Mask;
    /// `self <= other`.
    fn le(self, other: Self) -> Self::Mask;
    /// `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// `self == other`.
    fn eq(self, other: Self) -> Self::Mask;
    /// `if mask { yes } else { no }`, lane by lane.
    fn select(mask: Self::Mask, yes: Self, no: Self) -> Self;
    /// Whether any lane is true.
    fn any(mask: Self::Mask) -> bool;
    /// `self − a·b` for a product `a·b` that is exact (so that fusing the two changes no
    /// bit): one fused instruction on SIMD that has it, a multiply and a subtraction else.
    fn sub_exact_product(self, a: Self, b: f64) -> Self;
    /// `self·b + c`, rounded once (a fused multiply-add: the CPU's instruction where the
    /// code is built for one that has it, else the C library's `fma`, to the same bits).
    fn mul_add(self, b: Self, c: Self) -> Self;
    /// The sine and cosine of `r + n·π/2` from those of `r`, where the two lowest bits of
    /// `n_bits`'s IEEE bit pattern are `n`'s: an odd `n` swaps them, bit 1 negates the sine,
    /// and bit 0 ≠ bit 1 (`n mod 4` is 1 or 2) the cosine.
    fn to_quadrant(sin_r: Self, cos_r: Self, n_bits: Self) -> (Self, Self);
    /// The lanes.
    fn lanes(&self) -> &[f64];
    /// The lanes, to patch one.
    fn lanes_mut(&mut self) -> &mut [f64];
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(self, v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Self {
        f64::clamp(self, lo, hi)
    }
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn eq(self, other: Self) -> bool {
        self == other
    }
    #[inline(always)]
    fn select(mask: bool, yes: Self, no: Self) -> Self {
        if mask { yes } else { no }
    }
    #[inline(always)]
    fn any(mask: bool) -> bool {
        mask
    }
    #[inline(always)]
    fn sub_exact_product(self, a: Self, b: f64) -> Self {
        self - a * b
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        f64::mul_add(self, b, c)
    }
    // Bit arithmetic (an `xor`-swap; shifts and `xor`s for the signs), the same bits as `if`s
    // would give: where the `f64` kernels are built for baseline x86-64 (`sin_cos`, FK + J_b),
    // LLVM packs the angles into SSE2 registers, and SSE2 has no 64-bit compare or blend for
    // selects.
    #[inline(always)]
    fn to_quadrant(sin_r: Self, cos_r: Self, n_bits: Self) -> (Self, Self) {
        let n = n_bits.to_bits();
        let (s, c) = (sin_r.to_bits(), cos_r.to_bits());
        let differ = (s ^ c) & 0u64.wrapping_sub(n & 1);
        let (s, c) = (s ^ differ, c ^ differ);
        (
            f64::from_bits(s ^ ((n >> 1) << 63)),
            f64::from_bits(c ^ ((n ^ (n >> 1)) << 63)),
        )
    }
    #[inline(always)]
    fn lanes(&self) -> &[f64] {
        std::slice::from_ref(self)
    }
    #[inline(always)]
    fn lanes_mut(&mut self) -> &mut [f64] {
        std::slice::from_mut(self)
    }
}

/// A SIMD register of `f64`s (`pulp`'s native width for the CPU: 4 on AVX2, 8 on AVX-512, 1
/// without either): lane `i` of every value in a batch kernel belongs to configuration `i` of
/// the block. Every operation is the IEEE operation `f64` does, lane by lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Wide<S: Simd> {
    simd: S,
    pub v: S::f64s,
}

/// The truth values of a comparison of [`Wide`]s.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WideMask<S: Simd> {
    simd: S,
    m: S::m64s,
}

impl<S: Simd> Wide<S> {
    /// Every lane `v`, on `simd`.
    #[inline(always)]
    pub fn new(simd: S, v: f64) -> Self {
        Self {
            simd,
            v: simd.splat_f64s(v),
        }
    }
    /// `values` in the first lanes (as many as fit), `0.0` in any others.
    #[inline(always)]
    pub fn load(simd: S, values: &[f64]) -> Self {
        Self {
            simd,
            v: simd.partial_load_f64s(values),
        }
    }
    /// `self`, with lane `i` replaced by `value`.
    #[inline(always)]
    pub fn set_lane(self, i: usize, value: f64) -> Self {
        const INDEX: [f64; 16] = [
            0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0,
        ];
        let simd = self.simd;
        // A whole register's load (`partial_load` is a call into pulp's masked loads).
        let index = match S::as_simd_f64s(&INDEX).0.first() {
            Some(&index) => index,
            None => simd.splat_f64s(-1.0),
        };
        let at_i = simd.equal_f64s(index, simd.splat_f64s(i as f64));
        self.with(simd.select_f64s(at_i, simd.splat_f64s(value), self.v))
    }
    /// Whether `bit` is set in each lane's IEEE bit pattern.
    #[inline(always)]
    fn bit_set(self, bit: u64) -> WideMask<S> {
        let simd = self.simd;
        let bit = simd.splat_u64s(bit);
        let set = simd.and_u64s(simd.transmute_u64s_f64s(self.v), bit);
        self.mask(simd.equal_u64s(set, bit))
    }
    #[inline(always)]
    fn with(self, v: S::f64s) -> Self {
        Self { simd: self.simd, v }
    }
    #[inline(always)]
    fn mask(self, m: S::m64s) -> WideMask<S> {
        WideMask { simd: self.simd, m }
    }
}

macro_rules! wide_ops {
    ($($trait:ident $method:ident $simd_method:ident),*) => {$(
        impl<S: Simd> $trait for Wide<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                self.with(self.simd.$simd_method(self.v, other.v))
            }
        }
        impl<S: Simd> $trait<f64> for Wide<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: f64) -> Self {
                self.with(self.simd.$simd_method(self.v, self.simd.splat_f64s(other)))
            }
        }
    )*};
}
wide_ops!(Add add add_f64s, Sub sub sub_f64s, Mul mul mul_f64s, Div div div_f64s);

impl<S: Simd> Neg for Wide<S> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.with(self.simd.neg_f64s(self.v))
    }
}

impl<S: Simd> BitAnd for WideMask<S> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        let m = self.simd.and_m64s(self.m, other.m);
        Self { m, ..self }
    }
}

impl<S: Simd> BitOr for WideMask<S> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, other: Self) -> Self {
        let m = self.simd.or_m64s(self.m, other.m);
        Self { m, ..self }
    }
}

impl<S: Simd> WideMask<S> {
    /// `self ≠ other`, lane by lane.
    #[inline(always)]
    fn mask_xor(self, other: Self) -> Self {
        let m = self.simd.xor_m64s(self.m, other.m);
        Self { m, ..self }
    }
}

impl<S: Simd> Not for WideMask<S> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        let m = self.simd.not_m64s(self.m);
        Self { m, ..self }
    }
}

impl<S: Simd> Real for Wide<S> {
    type Mask = WideMask<S>;
    #[inline(always)]
    fn splat(self, v: f64) -> Self {
        Self::new(self.simd, v)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.with(self.simd.abs_f64s(self.v))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.with(self.simd.sqrt_f64s(self.v))
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        // f64::max: NaN in one operand gives the other.
        let take_other = self.simd.less_than_f64s(self.v, other.v);
        let is_nan = self.simd.not_m64s(self.simd.equal_f64s(self.v, self.v));
        let m = self.simd.or_m64s(take_other, is_nan);
        self.with(self.simd.select_f64s(m, other.v, self.v))
    }
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Self {
        // f64::clamp: NaN stays NaN.
        let (lo, hi) = (self.simd.splat_f64s(lo), self.simd.splat_f64s(hi));
        let below = self.simd.less_than_f64s(self.v, lo);
        let above = self.simd.greater_than_f64s(self.v, hi);
        let v = self.simd.select_f64s(below, lo, self.v);
        self.with(self.simd.select_f64s(above, hi, v))
    }
    #[inline(always)]
    fn lt(self, other: Self) -> WideMask<S> {
        self.mask(self.simd.less_than_f64s(self.v, other.v))
    }
    #[inline(always)]
    fn le(self, other: Self) -> WideMask<S> {
        self.mask(self.simd.less_than_or_equal_f64s(self.v, other.v))
    }
    #[inline(always)]
    fn gt(self, other: Self) -> WideMask<S> {
        self.mask(self.simd.greater_than_f64s(self.v, other.v))
    }
    #[inline(always)]
    fn eq(self, other: Self) -> WideMask<S> {
        self.mask(self.simd.equal_f64s(self.v, other.v))
    }
    #[inline(always)]
    fn select(mask: WideMask<S>, yes: Self, no: Self) -> Self {
        yes.with(mask.simd.select_f64s(mask.m, yes.v, no.v))
    }
    #[inline(always)]
    fn any(mask: WideMask<S>) -> bool {
        mask.simd.first_true_m64s(mask.m) < S::F64_LANES
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        self.with(self.simd.mul_add_f64s(self.v, b.v, c.v))
    }
    #[inline(always)]
    fn sub_exact_product(self, a: Self, b: f64) -> Self {
        if S::F64_LANES == 1 {
            // pulp's scalar fallback fuses in software (a library call): the same bits here.
            return self - a * b;
        }
        let simd = self.simd;
        self.with(simd.negate_mul_add_f64s(a.v, simd.splat_f64s(b), self.v))
    }
    // Masks and selects: one instruction each on AVX-512 (and pulp has no 64-bit shifts).
    #[inline(always)]
    fn to_quadrant(sin_r: Self, cos_r: Self, n_bits: Self) -> (Self, Self) {
        let (odd, bit1) = (n_bits.bit_set(1), n_bits.bit_set(2));
        let s = Self::select(odd, cos_r, sin_r);
        let c = Self::select(odd, sin_r, cos_r);
        let differ = odd.mask_xor(bit1);
        (Self::select(bit1, -s, s), Self::select(differ, -c, c))
    }
    #[inline(always)]
    fn lanes(&self) -> &[f64] {
        bytemuck::cast_slice(std::slice::from_ref(&self.v))
    }
    #[inline(always)]
    fn lanes_mut(&mut self) -> &mut [f64] {
        bytemuck::cast_slice_mut(std::slice::from_mut(&mut self.v))
    }
}

/// A 3-vector of [`Real`]s (the kernels' own, so that every product is written out in one
/// order for the single and the batch calls).
#[derive(Clone, Copy, Debug)]
pub(crate) struct V3<R> {
    pub x: R,
    pub y: R,
    pub z: R,
}

impl<R: Real> V3<R> {
    #[inline(always)]
    pub fn new(x: R, y: R, z: R) -> Self {
        Self { x, y, z }
    }
    #[inline(always)]
    pub fn scale(self, k: R) -> Self {
        Self::new(self.x * k, self.y * k, self.z * k)
    }
    #[inline(always)]
    pub fn scale_f(self, k: f64) -> Self {
        Self::new(self.x * k, self.y * k, self.z * k)
    }
    #[inline(always)]
    pub fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
    #[inline(always)]
    pub fn neg(self) -> Self {
        Self::new(-self.x, -self.y, -self.z)
    }
    #[inline(always)]
    pub fn dot(self, o: Self) -> R {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        Self::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    #[inline(always)]
    pub fn norm(self) -> R {
        self.dot(self).sqrt()
    }
    /// Lane `i` as an `f64` vector.
    #[inline(always)]
    pub fn lane(&self, i: usize) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.x.lanes()[i], self.y.lanes()[i], self.z.lanes()[i])
    }
}
