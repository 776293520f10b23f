//! The one numeric vocabulary of urdraw: concrete `f64`, static sizes.
//!
//! Angles are radians and lengths metres everywhere in this crate.

// The fdlibm constants below are kept digit for digit as published.
#![allow(clippy::excessive_precision)]

use nalgebra::{Matrix3, Matrix6, SVector, Vector3};

use crate::lanes::Real;

/// Six joint values (positions in rad, speeds in rad/s), joint 1 (base) first.
pub type JointVector = SVector<f64, 6>;
/// A 3-vector (metres, or unitless for directions).
pub type Vec3 = Vector3<f64>;
/// A 3×3 matrix.
pub type Mat3 = Matrix3<f64>;
/// A 6×6 matrix (Jacobians, adjoints).
pub type Mat6 = Matrix6<f64>;

/// `2π`.
pub const TAU: f64 = std::f64::consts::TAU;

/// Wraps an angle into `(-π, π]`.
#[inline]
pub fn wrap_to_pi(angle_rad: f64) -> f64 {
    if angle_rad.abs() >= 1.0e15 || angle_rad.is_nan() {
        return wrap_huge_to_pi(angle_rad);
    }
    let wrapped = angle_rad - TAU * round_small(angle_rad * (1.0 / TAU));
    if wrapped <= -std::f64::consts::PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

/// [`wrap_to_pi`] of any [`Real`] whose lanes are finite and below 1e15 in size, with the
/// same arithmetic (so bit for bit the same there); NaN stays NaN.
#[inline(always)]
pub(crate) fn wrap_small<R: Real>(angle_rad: R) -> R {
    let wrapped = angle_rad - round_small(angle_rad * (1.0 / TAU)) * TAU;
    R::select(
        wrapped.le(wrapped.splat(-std::f64::consts::PI)),
        wrapped + TAU,
        wrapped,
    )
}

/// [`wrap_to_pi`] of huge and NaN angles: out of line, so that the compiler does not turn the
/// test into a select that calls the library's `round` on every angle.
#[cold]
#[inline(never)]
fn wrap_huge_to_pi(angle_rad: f64) -> f64 {
    angle_rad - TAU * (angle_rad / TAU).round()
}

/// Sine and cosine of `x` (radians) in one call.
///
/// The kinematics hot paths (FK, Jacobian, IK) need six of these per call; the C library's
/// `sin` and `cos` would be most of their cost. This is fdlibm's scheme: Cody–Waite reduction
/// by `π/2` with a three-part constant, then fdlibm's minimax kernels on `[-π/4, π/4]`
/// (their polynomials evaluated by Estrin's scheme rather than fdlibm's Horner form). For
/// `|x| ≤ 1e5` it is within 2 ulp of the correctly rounded result (tested against `f64::sin_cos`
/// over seeded random inputs); larger or non-finite inputs go to the standard library. The
/// UR-layout kernels use the same scheme with fused polynomials (`sin_cos_n`, crate-private),
/// so their sines may differ from this one's in the last bit.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() > 1.0e5 || !x.is_finite() {
        return x.sin_cos();
    }
    sin_cos_core::<f64, false>(x)
}

/// [`sin_cos`] of `N` angles at once, lane by lane with the same arithmetic (so the results
/// are bit-identical), written without branches so that the compiler can vectorise it; the
/// rare lanes outside the fast path (`|x| > 1e5`, non-finite) are redone with the standard
/// library afterwards.
#[inline]
pub fn sin_cos_lanes<const N: usize>(x: &[f64; N]) -> ([f64; N], [f64; N]) {
    sin_cos_lanes_of::<f64, N, false>(x)
}

/// The kinematics kernels' sines and cosines, of any [`Real`] (each of the `N` values may
/// itself be a batch's lanes): [`sin_cos_lanes`] with its polynomials in fused multiply-adds,
/// two roundings fewer a step and half the instructions. The kernels run where the CPU's
/// FMA is compiled in (`pulp`'s dispatch) or on SIMD registers; elsewhere `f64::mul_add` is
/// the C library's `fma`, slow but the same bits, so a batch and a single call agree on every
/// CPU.
#[inline(always)]
pub(crate) fn sin_cos_n<R: Real, const N: usize>(x: &[R; N]) -> ([R; N], [R; N]) {
    sin_cos_lanes_of::<R, N, true>(x)
}

/// [`sin_cos_lanes`] (`FUSED` false) or [`sin_cos_n`] (true).
#[inline(always)]
fn sin_cos_lanes_of<R: Real, const N: usize, const FUSED: bool>(x: &[R; N]) -> ([R; N], [R; N]) {
    let (mut sines, mut cosines) = (*x, *x);
    for i in 0..N {
        (sines[i], cosines[i]) = sin_cos_core::<R, FUSED>(x[i]);
    }
    for i in 0..N {
        // `!(|x| <= 1e5)` is also true for NaN and the infinities.
        if R::any(!x[i].abs().le(x[i].splat(1.0e5))) {
            (sines[i], cosines[i]) = redo_rare_lanes(x[i], sines[i], cosines[i]);
        }
    }
    (sines, cosines)
}

/// The lanes of `x` outside [`sin_cos_core`]'s range, by the standard library: out of line,
/// so that the kernels' registers need not survive its calls on the common path.
#[cold]
#[inline(never)]
fn redo_rare_lanes<R: Real>(x: R, mut sines: R, mut cosines: R) -> (R, R) {
    for (j, &v) in x.lanes().iter().enumerate() {
        if v.abs() > 1.0e5 || !v.is_finite() {
            (sines.lanes_mut()[j], cosines.lanes_mut()[j]) = v.sin_cos();
        }
    }
    (sines, cosines)
}

/// The fast path of [`sin_cos`] (`|x| ≤ 1e5`), without branches: the quadrant's swap and
/// signs are bit arithmetic on one `f64` and selects on a batch's lanes
/// ([`Real::to_quadrant`]).
#[inline(always)]
fn sin_cos_core<R: Real, const FUSED: bool>(x: R) -> (R, R) {
    const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
    const PIO2_3: f64 = 2.022_266_248_711_166_455_8e-21;
    const S1: f64 = -1.666_666_666_666_663_243_48e-01;
    const S2: f64 = 8.333_333_333_322_489_461_24e-03;
    const S3: f64 = -1.984_126_982_985_794_931_34e-04;
    const S4: f64 = 2.755_731_370_707_006_767_89e-06;
    const S5: f64 = -2.505_076_025_340_686_341_95e-08;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    const C1: f64 = 4.166_666_666_666_660_190_37e-02;
    const C2: f64 = -1.388_888_888_887_410_957_49e-03;
    const C3: f64 = 2.480_158_728_947_672_941_78e-05;
    const C4: f64 = -2.755_731_435_139_066_330_35e-07;
    const C5: f64 = 2.087_572_321_298_174_827_90e-09;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let k = |v| x.splat(v);
    // fdlibm's split of π/2 in three (e_rem_pio2.c: PIO2_1 + PIO2_2 + PIO2_3, the first two
    // with their low 20 bits zero, so n times them is exact); then
    // __kernel_sin / __kernel_cos (fdlibm k_sin.c, k_cos.c).
    // n = round(x·2/π) as round_small finds it; `shifted` = 1.5·2⁵² + n exactly, whose
    // mantissa's low bits are n's (1.5·2⁵² is a multiple of 4, and its ulp is 1).
    let shifted = x * FRAC_2_PI + MAGIC;
    let n = shifted - MAGIC;
    // n·PIO2_1 and n·PIO2_2 are exact (|n| < 2^17, at most 33 significant bits), so the two
    // steps may be fused without changing a bit; n·PIO2_3 is rounded, and stays apart.
    let r = x.sub_exact_product(n, PIO2_1).sub_exact_product(n, PIO2_2) - n * PIO2_3;
    let z = r * r;
    // The kernels' polynomials by Estrin's scheme (three levels deep, not Horner's six: the
    // batches were waiting on the chain).
    let z2 = z * z;
    let z4 = z2 * z2;
    let (cos_poly, sin_r) = if FUSED {
        /// `c[0] + z·c[1] + z²·(c[2] + z·c[3]) + z⁴·(c[4] + z·c[5])` in fused steps (a
        /// function: a closure was not inlined into the SIMD function).
        #[inline(always)]
        fn poly<R: Real>(z: R, z2: R, z4: R, c: [f64; 6]) -> R {
            let low = z.mul_add(z.splat(c[1]), z.splat(c[0]));
            let middle = z2.mul_add(z.mul_add(z.splat(c[3]), z.splat(c[2])), low);
            z4.mul_add(z.mul_add(z.splat(c[5]), z.splat(c[4])), middle)
        }
        let sin_poly = poly(z, z2, z4, [S1, S2, S3, S4, S5, S6]);
        let cos_poly = poly(z, z2, z4, [C1, C2, C3, C4, C5, C6]);
        (cos_poly, (r * z).mul_add(sin_poly, r))
    } else {
        let sin_poly = (z * S2 + S1) + z2 * (z * S4 + S3) + z4 * (z * S6 + S5);
        let cos_poly = (z * C2 + C1) + z2 * (z * C4 + C3) + z4 * (z * C6 + C5);
        (cos_poly, r + r * z * sin_poly)
    };
    let hz = z * 0.5;
    let w = k(1.0) - hz;
    let cos_r = if FUSED {
        w + z2.mul_add(cos_poly, (k(1.0) - w) - hz)
    } else {
        w + (((k(1.0) - w) - hz) + z2 * cos_poly)
    };
    // The quadrant n mod 4 from those bits (|n| < 2^17 for |x| ≤ 1e5; the caller redoes
    // other lanes): odd quadrants swap sine and cosine, quadrants 2 and 3 negate the sine, and
    // 1 and 2 (bit 0 ≠ bit 1) the cosine.
    R::to_quadrant(sin_r, cos_r, shifted)
}

/// fdlibm's first two parts of π/2 (e_rem_pio2.c), their low 20 bits zero: `n` times either
/// is exact for `|n| < 2^20`.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17;
const PIO2_2: f64 = 6.077_100_506_303_965_976_6e-11;

/// Rounds to the nearest integer (ties to even) for `|x| < 2^51`, with two additions: the
/// standard `round` is a library call on baseline x86-64.
#[inline(always)]
fn round_small<R: Real>(x: R) -> R {
    (x + MAGIC) - MAGIC
}

/// `1.5 · 2^52`: adding it rounds to an integer (ties to even) for `|x| < 2^51`.
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// `atan2(y, x)` in `(−π, π]`, within 2 ulp of the standard library's (tested), and several
/// times faster than the library call on baseline x86-64: it reduces to the first octant and
/// then to `|t| ≤ tan(π/8)` with a single division and no data-dependent branch, where
/// fdlibm's minimax polynomial (s_atan.c, valid to `|t| < 7/16`) is exact to 1 ulp. Zeros,
/// infinities, NaN and extreme ratios go to the standard library.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    if needs_std_atan2(y, x) {
        return y.atan2(x);
    }
    atan2_core(y, x).0
}

/// [`atan2`] of `N` pairs at once, lane by lane with the same arithmetic (so the results are
/// bit-identical), written without branches so that the compiler can vectorise it; the rare
/// lanes outside the fast path are redone with the standard library afterwards.
#[inline]
pub fn atan2_lanes<const N: usize>(y: &[f64; N], x: &[f64; N]) -> [f64; N] {
    atan2_n(y, x)
}

/// [`atan2_lanes`] of any [`Real`]: each of the `N` values may itself be a batch's lanes.
#[inline(always)]
pub(crate) fn atan2_n<R: Real, const N: usize>(y: &[R; N], x: &[R; N]) -> [R; N] {
    let mut out = *x;
    // `x < x`: false in every lane, NaN or not.
    let Some(mut rare) = x.first().map(|&x| x.lt(x)) else {
        return out; // N = 0
    };
    for i in 0..N {
        let (angle, outside) = atan2_core(y[i], x[i]);
        out[i] = angle;
        rare = rare | outside;
    }
    // One test for all N (no branch per value in the common case), then value by value.
    if R::any(rare) {
        for i in 0..N {
            for (j, (&yv, &xv)) in y[i].lanes().iter().zip(x[i].lanes()).enumerate() {
                if needs_std_atan2(yv, xv) {
                    out[i].lanes_mut()[j] = yv.atan2(xv);
                }
            }
        }
    }
    out
}

/// Zeros, infinities, NaN and extreme ratios: outside [`atan2_core`]'s range.
#[inline(always)]
fn needs_std_atan2(y: f64, x: f64) -> bool {
    let (ay, ax) = (y.abs(), x.abs());
    !(ax > 0.0 && ay > 0.0 && ax < f64::INFINITY && ay < f64::INFINITY)
        || ay > ax * 1e300
        || ax > ay * 1e300
}

/// The fast path of [`atan2`], for finite non-zero `x`, `y` of comparable size, and whether
/// the pair is outside it (every pair [`needs_std_atan2`] names, tested on the reduced pair:
/// a zero or NaN smaller or an infinite, NaN or 10³⁰⁰ times larger larger one).
#[inline(always)]
fn atan2_core<R: Real>(y: R, x: R) -> (R, R::Mask) {
    const PI_HI: f64 = std::f64::consts::PI;
    const PI_LO: f64 = 1.224_646_799_147_353_207_2e-16;
    const PIO2_HI: f64 = std::f64::consts::FRAC_PI_2;
    const PIO2_LO: f64 = 6.123_233_995_736_766_035_9e-17;
    const PIO4_HI: f64 = std::f64::consts::FRAC_PI_4;
    const PIO4_LO: f64 = 3.061_616_997_868_383_017_93e-17;
    const TAN_PI_8: f64 = 0.414_213_562_373_095_1;
    const AT: [f64; 11] = [
        3.333_333_333_333_293_180_27e-01,
        -1.999_999_999_987_648_324_76e-01,
        1.428_571_427_250_346_637_11e-01,
        -1.111_111_040_546_235_578_80e-01,
        9.090_887_133_436_506_561_96e-02,
        -7.691_876_205_044_829_994_95e-02,
        6.661_073_137_387_531_206_69e-02,
        -5.833_570_133_790_573_486_45e-02,
        4.976_877_994_615_932_360_17e-02,
        -3.653_157_274_421_691_552_70e-02,
        1.628_582_011_536_578_236_23e-02,
    ];
    let k = |v| x.splat(v);
    let (ay, ax) = (y.abs(), x.abs());
    let swap = ay.gt(ax);
    let (n, d) = (R::select(swap, ax, ay), R::select(swap, ay, ax));
    // atan(n/d) = π/4 + atan((n − d)/(n + d)) when n/d > tan(π/8).
    let big = n.gt(d * TAN_PI_8);
    let num = R::select(big, n - d, n);
    let den = R::select(big, n + d, d);
    let hi = R::select(big, k(PIO4_HI), k(0.0));
    let lo = R::select(big, k(PIO4_LO), k(0.0));
    let t = num / den;
    let z = t * t;
    let w = z * z;
    let s1 = z * (((((w * AT[10] + AT[8]) * w + AT[6]) * w + AT[4]) * w + AT[2]) * w + AT[0]);
    let s2 = w * ((((w * AT[9] + AT[7]) * w + AT[5]) * w + AT[3]) * w + AT[1]);
    let octant = hi - ((t * (s1 + s2) - lo) - t);
    let first_quadrant = R::select(swap, (k(PIO2_HI) - octant) + PIO2_LO, octant);
    let angle = R::select(
        x.lt(k(0.0)),
        (k(PI_HI) - first_quadrant) + PI_LO,
        first_quadrant,
    );
    let outside = !(n.gt(k(0.0)) & d.lt(k(f64::INFINITY)) & d.le(n * 1e300));
    (R::select(y.lt(k(0.0)), -angle, angle), outside)
}

/// The skew-symmetric matrix `[v]×` with `[v]× u = v × u`.
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `v` for a message: as written (`0.25`, `1400`) from 1e-4 to 1e6, in exponent form outside
/// (`1e308`, `1e-12`), so that no number prints as 309 digits.
pub fn short(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::Wide;
    use pulp::Simd;
    use rand::{Rng, SeedableRng, rngs::SmallRng};

    /// The kernels' sines and cosines in SIMD lanes (the batches' and the dispatched single
    /// FK's: the first two reduction steps fused, and the polynomials) are those of one `f64`
    /// (`f64::mul_add`) bit for bit, at every width this CPU has, over the whole fast path and
    /// the lanes redone by std; and within 2 ulp of std, as `sin_cos` is.
    #[test]
    fn sin_cos_in_lanes_is_the_scalar_one_at_every_simd_width() {
        // The fused steps rely on n·PIO2_1 and n·PIO2_2 being exact: the constants' low 20
        // bits are zero. Random inputs cannot show it: fusing the rounded n·PIO2_3 too
        // changed none of these; only a remainder within ~1e-16 of a multiple of π/2 would.
        let low_20_bits = (1u64 << 20) - 1;
        assert_eq!(PIO2_1.to_bits() & low_20_bits, 0);
        assert_eq!(PIO2_2.to_bits() & low_20_bits, 0);
        let mut rng = SmallRng::seed_from_u64(99);
        let xs: Vec<f64> = (0..20_000)
            .map(|i| match i % 3 {
                0 => rng.random_range(-20.0..20.0),
                1 => rng.random_range(-1.0e5..1.0e5),
                // Near multiples of π/2, where the reduction cancels.
                _ => f64::from(rng.random_range(-60_000..60_000)) * std::f64::consts::FRAC_PI_2,
            })
            .chain([
                0.0,
                -0.0,
                1.0e5,
                -1.0e5,
                1.000_01e5,
                1e300,
                f64::INFINITY,
                f64::NAN,
            ])
            .collect();
        fn check<S: Simd>(simd: S, xs: &[f64], name: &str) {
            let bits = |v: f64| if v.is_nan() { f64::NAN } else { v }.to_bits();
            for chunk in xs.chunks(S::F64_LANES) {
                let ([s], [c]) = sin_cos_n(&[Wide::load(simd, chunk)]);
                for (j, &x) in chunk.iter().enumerate() {
                    let ([want_s], [want_c]) = sin_cos_n(&[x]);
                    assert_eq!(bits(s.lanes()[j]), bits(want_s), "{name}: sin({x})");
                    assert_eq!(bits(c.lanes()[j]), bits(want_c), "{name}: cos({x})");
                    let (std_s, std_c) = x.sin_cos();
                    let close = |a: f64, b: f64| {
                        (a - b).abs() <= 2.3e-16
                            || a.to_bits() == b.to_bits()
                            || (a.is_nan() && b.is_nan())
                    };
                    assert!(
                        close(want_s, std_s) && close(want_c, std_c),
                        "{name}: sin_cos({x}) = ({want_s}, {want_c}), std ({std_s}, {std_c})"
                    );
                }
            }
        }
        check(pulp::Scalar::new(), &xs, "scalar");
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(simd) = pulp::x86::V3::try_new() {
                simd.vectorize(|| check(simd, &xs, "AVX2"));
            }
            if let Some(simd) = pulp::x86::V4::try_new() {
                simd.vectorize(|| check(simd, &xs, "AVX-512"));
            }
        }
    }

    #[test]
    fn sin_cos_matches_std_within_two_ulp() {
        let mut rng = SmallRng::seed_from_u64(1234);
        for i in 0..200_000 {
            let x: f64 = if i % 2 == 0 {
                rng.random_range(-20.0..20.0)
            } else {
                rng.random_range(-1.0e5..1.0e5)
            };
            let (s, c) = sin_cos(x);
            let (s_ref, c_ref) = x.sin_cos();
            assert!((s - s_ref).abs() <= 2.3e-16, "sin({x}) = {s}, std {s_ref}");
            assert!((c - c_ref).abs() <= 2.3e-16, "cos({x}) = {c}, std {c_ref}");
        }
        for x in [
            0.0,
            -0.0,
            std::f64::consts::FRAC_PI_2,
            std::f64::consts::PI,
            1e-300,
        ] {
            let (s, c) = sin_cos(x);
            assert!(
                (s - x.sin()).abs() <= 1.2e-16 && (c - x.cos()).abs() <= 1.2e-16,
                "{x}"
            );
        }
        assert!(sin_cos(f64::NAN).0.is_nan());
        assert_eq!(sin_cos(1e300), 1e300_f64.sin_cos());
    }

    #[test]
    fn atan2_matches_std_within_two_ulp() {
        let mut rng = SmallRng::seed_from_u64(4321);
        for i in 0..200_000 {
            let scale = [1e-12, 1e-3, 1.0, 1e3][i % 4];
            let y: f64 = rng.random_range(-1.0..1.0) * scale;
            let x: f64 = rng.random_range(-1.0..1.0) * [1e-12, 1e-3, 1.0, 1e3][(i / 4) % 4];
            let (got, want) = (atan2(y, x), y.atan2(x));
            let ulp = f64::EPSILON * want.abs().max(f64::MIN_POSITIVE);
            assert!(
                (got - want).abs() <= 2.0 * ulp,
                "atan2({y}, {x}) = {got}, std {want}"
            );
        }
        for (y, x) in [
            (0.0, 1.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, 0.0),
        ] {
            assert_eq!(atan2(y, x), f64::atan2(y, x), "atan2({y}, {x})");
        }
        assert!(atan2(f64::NAN, 1.0).is_nan());
        assert_eq!(atan2(1.0, -1.0), 3.0 * std::f64::consts::FRAC_PI_4);
    }

    #[test]
    fn sin_cos_lanes_is_bit_identical_to_sin_cos_including_special_lanes() {
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let special = [0.0, -0.0, 1e5, -1e5, 1.5e5, f64::NAN, f64::INFINITY, 1e300];
        for round in 0..4096 {
            let x: [f64; 8] = std::array::from_fn(|i| {
                if round % 64 == 0 {
                    special[i]
                } else {
                    // Every quadrant, and every scale up to the fast path's end.
                    (2.0 * next() - 1.0) * 10f64.powi(round % 6)
                }
            });
            let (s, c) = sin_cos_lanes(&x);
            for i in 0..8 {
                let (s1, c1) = sin_cos(x[i]);
                assert_eq!(
                    (s[i].to_bits(), c[i].to_bits()),
                    (s1.to_bits(), c1.to_bits()),
                    "{}",
                    x[i]
                );
            }
        }
    }

    #[test]
    fn atan2_lanes_is_bit_identical_to_atan2_including_special_lanes() {
        let mut rng = SmallRng::seed_from_u64(99);
        let specials = [
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            1e-310,
            1e300,
        ];
        for i in 0..20_000 {
            let mut pick = |k: usize| -> f64 {
                if (i + k).is_multiple_of(5) {
                    specials[(i / 5 + k) % specials.len()]
                } else {
                    rng.random_range(-2.0..2.0)
                }
            };
            let y: [f64; 8] = std::array::from_fn(&mut pick);
            let x: [f64; 8] = std::array::from_fn(|k| pick(k + 3));
            let got = atan2_lanes(&y, &x);
            for k in 0..8 {
                let want = atan2(y[k], x[k]);
                assert!(
                    got[k].to_bits() == want.to_bits() || (got[k].is_nan() && want.is_nan()),
                    "lane {k}: atan2({}, {}) = {} in lanes, {want} alone",
                    y[k],
                    x[k],
                    got[k]
                );
            }
        }
    }

    #[test]
    fn wrap_to_pi_lands_in_half_open_interval() {
        let pi = std::f64::consts::PI;
        assert_eq!(wrap_to_pi(pi), pi);
        assert_eq!(wrap_to_pi(-pi), pi);
        assert!((wrap_to_pi(3.0 * pi + 0.1) - (-pi + 0.1)).abs() < 1e-12);
        assert!((wrap_to_pi(-7.0) - (-7.0 + TAU)).abs() < 1e-15);
    }
}
