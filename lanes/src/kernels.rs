//! Branch-free scalar kernels of `exp`, `ln` and `sin_cos`.
//!
//! Each kernel is a straight line of IEEE `+ - * /`, comparisons turned into selects,
//! and integer bit operations on the `f64` representation (add, sub, and, or, xor,
//! logical shifts: all of them exist on packed 64-bit lanes in SSE2), plus, in `exp`,
//! loads from a 128-entry table at an index made of those bits. There is no
//! `mul_add`, no `f64 <-> i64` conversion (the magic-number trick replaces it: the
//! packed conversions need AVX-512DQ) and no libm call. Rust never contracts `a * b + c`
//! into an FMA, so every kernel gives the same bits on every x86-64 target and for
//! every lane count: the lane methods of [`crate::F64s`] call these same functions
//! lane by lane inside a loop that LLVM vectorises.
//!
//! `ln` and `sin_cos` follow fdlibm/musl (same reductions and polynomial coefficients),
//! `exp` Tang's table-driven reduction (as musl's exp does, with its own table and
//! Taylor coefficients); their data-dependent branches are replaced by unconditional
//! work: the extra reduction rounds of `sin_cos` always run, special cases are patched
//! in by selects at the end.

// The polynomial and pi/2 constants keep the digits fdlibm publishes them with, so
// that they can be checked against the source; they parse to the intended doubles.
#![allow(clippy::excessive_precision)]

/// `1.5 * 2^52`: adding it to a double of magnitude below `2^51` rounds that double to
/// the nearest integer (ties to even) and leaves the integer, in two's complement, in
/// the low bits of the sum's representation.
const SHIFT: f64 = 6_755_399_441_055_744.0;
const SHIFT_BITS: u64 = 0x4338_0000_0000_0000;

const SIGN: u64 = 0x8000_0000_0000_0000;

// ---------------------------------------------------------------------------- exp

const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// `ln 2` to 32 bits (`0x3fe62e42fee00000`): `n * LN2_HI` is exact for `|n| < 2^21`.
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
/// `ln 2 - LN2_HI` (`0x3dea39ef35793c76`).
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;

/// Above this, `exp` overflows anyway; clamping keeps `n` (and the exponent fields
/// built from it) in range.
const EXP_HI: f64 = 710.0;
/// Below this (`exp(-745.1332...)` is half the smallest subnormal) the result rounds
/// to zero anyway.
const EXP_LO: f64 = -746.0;

// Taylor coefficients 1/k!, k = 2..=5. On |r| <= ln2/256 (+ the rounding of `k`) the
// truncation error is r^6/6! < 6e-19, under 0.003 ulp of the result (>= 1/sqrt(2)).
const E2: f64 = 1.0 / 2.0;
const E3: f64 = 1.0 / 6.0;
const E4: f64 = 1.0 / 24.0;
const E5: f64 = 1.0 / 120.0;

/// log2 of the table's size: `x = (128 n + i) ln2/128 + r`.
const EXP_TABLE_BITS: u32 = 7;
const EXP_TABLE_SIZE: usize = 1 << EXP_TABLE_BITS;
/// `128 / ln 2` (an exact power-of-two scaling of `LOG2_E`).
const EXP_INV_STEP: f64 = LOG2_E * EXP_TABLE_SIZE as f64;
/// `ln2/128` in two parts, `LN2_HI` and `LN2_LO` scaled exactly: `k * EXP_STEP_HI` is
/// exact for `|k| < 2^21`, and `|k| <= 746 * 185 < 2^18`.
const EXP_STEP_HI: f64 = LN2_HI / EXP_TABLE_SIZE as f64;
const EXP_STEP_LO: f64 = LN2_LO / EXP_TABLE_SIZE as f64;

/// `[hi, tail]` with `2^(i/128) = hi (1 + tail)`, `hi` the nearest double: computed when
/// the crate compiles, in double-double arithmetic (about 100 bits), from `ln 2`.
static EXP_TABLE: [[f64; 2]; EXP_TABLE_SIZE] = table::exp_table();

/// `e^x`: `x = (128 n + i) ln2/128 + r` with `|r| <= ln2/256`, so
/// `e^x = 2^n 2^(i/128) e^r`: `2^(i/128)` from a 128-entry table (value and relative
/// tail), `e^r - 1` by a degree-5 Taylor polynomial, then `* 2^n` as two exact
/// power-of-two factors so that subnormal results are rounded once and `n = 1024` does
/// not need an exponent field of 2047. The table replaced a degree-13 polynomial on
/// `|r| <= ln2/2` (issue "Throws per second, second push"): 21 floating-point operations
/// instead of 43, for two loads, and still within 1 ulp (lanes/tests/accuracy.rs).
#[inline(always)]
pub(crate) fn exp(x: f64) -> f64 {
    let nan = x.is_nan();
    let x = if x > EXP_HI { EXP_HI } else { x };
    let x = if x < EXP_LO { EXP_LO } else { x };

    let t = x * EXP_INV_STEP + SHIFT;
    let k = t - SHIFT;
    // Cody-Waite: x - k*EXP_STEP_HI is exact (the product by the trailing zeros of
    // EXP_STEP_HI, the difference by Sterbenz's lemma); the second step rounds once, an
    // error below 2^-61 of |r| <= 0.0028, far under the final rounding.
    let r = (x - k * EXP_STEP_HI) - k * EXP_STEP_LO;

    // k + 2048*128 >= 0 in the low bits of t: the table index is its low 7 bits, the
    // rest is n + 2048 in [971, 3073] (logical shifts only: SSE2 has no packed 64-bit
    // arithmetic shift).
    let b = t
        .to_bits()
        .wrapping_sub(SHIFT_BITS)
        .wrapping_add(2048 << EXP_TABLE_BITS);
    let [hi, tail] = EXP_TABLE[(b as usize) & (EXP_TABLE_SIZE - 1)];
    let m = b >> EXP_TABLE_BITS;

    // 2^(i/128) e^r = hi (1 + tail + (e^r - 1)) to ~2^-65: one rounding that matters, the
    // last addition, so the result is within about 0.51 ulp before scaling.
    let r2 = r * r;
    let q = tail + (r + r2 * ((E2 + r * E3) + r2 * (E4 + r * E5)));
    let p = hi + hi * q;

    // 2^n = 2^n1 2^n2, n1 = floor(n/2).
    let e1 = (m >> 1).wrapping_sub(1); // n1 + 1023
    let e2 = m.wrapping_sub(m >> 1).wrapping_sub(1); // n2 + 1023
    let s1 = f64::from_bits(e1 << 52);
    let s2 = f64::from_bits(e2 << 52);
    let y = (p * s1) * s2;
    if nan {
        f64::NAN
    } else {
        y
    }
}

/// The table of [`exp`], built once by the compiler (`const fn`).
mod table {
    use super::EXP_TABLE_SIZE;

    /// A double-double `hi + lo`, `|lo| <= ulp(hi)/2`: only to build the table.
    #[derive(Clone, Copy)]
    struct DoubleDouble(f64, f64);

    /// `ln 2` as a double-double: `LN_2` is its nearest double (`0x3fe62e42fefa39ef`),
    /// the rest `0x3c7abc9e3b39803f`.
    const LN2_DD: DoubleDouble =
        DoubleDouble(std::f64::consts::LN_2, 2.319_046_813_846_299_558_42e-17);

    /// `a + b` exactly as a double-double, `|a| >= |b|` (Fast2Sum).
    const fn quick_two_sum(a: f64, b: f64) -> DoubleDouble {
        let s = a + b;
        DoubleDouble(s, b - (s - a))
    }

    /// `a * b` exactly as a double-double (Dekker's product; no FMA).
    const fn two_prod(a: f64, b: f64) -> DoubleDouble {
        const fn split(a: f64) -> (f64, f64) {
            let c = 134_217_729.0 * a; // 2^27 + 1
            let hi = c - (c - a);
            (hi, a - hi)
        }
        let p = a * b;
        let (ah, al) = split(a);
        let (bh, bl) = split(b);
        DoubleDouble(p, ((ah * bh - p) + ah * bl + al * bh) + al * bl)
    }

    const fn dd_add(a: DoubleDouble, b: DoubleDouble) -> DoubleDouble {
        let (s, e) = super::two_sum(a.0, b.0);
        quick_two_sum(s, e + (a.1 + b.1))
    }

    const fn dd_mul(a: DoubleDouble, b: DoubleDouble) -> DoubleDouble {
        let p = two_prod(a.0, b.0);
        quick_two_sum(p.0, p.1 + (a.0 * b.1 + a.1 * b.0))
    }

    /// `a / d` for a small integer `d`.
    const fn dd_div(a: DoubleDouble, d: f64) -> DoubleDouble {
        let q1 = a.0 / d;
        let p = two_prod(q1, d);
        let q2 = (((a.0 - p.0) - p.1) + a.1) / d;
        quick_two_sum(q1, q2)
    }

    /// `2^(i/128)` for every `i`, as `e^(i ln2/128)` by its Taylor series in double-double
    /// arithmetic: on `[0, ln2)` 28 terms leave a truncation error below 1e-35.
    pub(super) const fn exp_table() -> [[f64; 2]; EXP_TABLE_SIZE] {
        let mut table = [[0.0; 2]; EXP_TABLE_SIZE];
        let mut i = 0;
        while i < EXP_TABLE_SIZE {
            let a = dd_div(
                dd_mul(LN2_DD, DoubleDouble(i as f64, 0.0)),
                EXP_TABLE_SIZE as f64,
            );
            let mut sum = DoubleDouble(1.0, 0.0);
            let mut term = DoubleDouble(1.0, 0.0);
            let mut k = 1;
            while k < 28 {
                term = dd_div(dd_mul(term, a), k as f64);
                sum = dd_add(sum, term);
                k += 1;
            }
            table[i] = [sum.0, sum.1 / sum.0];
            i += 1;
        }
        table
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        /// Each entry squared is the entry of twice its index (times 2 past 128), to
        /// double-double precision: with `2^0` and `2^(64/128)` pinned this fixes every
        /// entry, since repeated squaring takes each index to 64.
        #[test]
        fn the_table_holds_two_to_the_i_over_128() {
            let t = &crate::kernels::EXP_TABLE;
            assert_eq!(t[0], [1.0, 0.0]);
            assert_eq!(t[64][0], std::f64::consts::SQRT_2);
            let value = |i: usize| quick_two_sum(t[i][0], t[i][0] * t[i][1]);
            for i in 0..EXP_TABLE_SIZE {
                let square = dd_mul(value(i), value(i));
                let j = 2 * i % EXP_TABLE_SIZE;
                let scale = if 2 * i >= EXP_TABLE_SIZE { 2.0 } else { 1.0 };
                let want = dd_mul(value(j), DoubleDouble(scale, 0.0));
                let diff = (square.0 - want.0) + (square.1 - want.1);
                assert!(
                    diff.abs() < 1e-30,
                    "entry {i}: its square is {diff:e} off entry {j}"
                );
            }
        }
    }
}

// ----------------------------------------------------------------------------- ln

/// Representation of `sqrt(1/2)`: the mantissa is reduced to `[sqrt(1/2), sqrt(2))`.
const SQRT_HALF_BITS: u64 = 0x3fe6_a09e_667f_3bcd;
const MANT: u64 = 0x000f_ffff_ffff_ffff;
/// `2^52 + 2048` as the double that, with `k + 2048` in its low mantissa bits, is
/// `2^52 + 2048 + k` (integer to double without a conversion instruction).
const K_MAGIC_BITS: u64 = 0x4330_0000_0000_0000;
const K_MAGIC: f64 = 4_503_599_627_370_496.0 + 2048.0;
const TWO54: f64 = 18_014_398_509_481_984.0;

// fdlibm e_log.c: minimax for (ln(1+f) - 2s - s*R... ) in s^2, |error| < 2^-58.45.
const LG1: f64 = 6.666_666_666_666_735_130e-1;
const LG2: f64 = 3.999_999_999_940_941_908e-1;
const LG3: f64 = 2.857_142_874_366_239_149e-1;
const LG4: f64 = 2.222_219_843_214_978_396e-1;
const LG5: f64 = 1.818_357_216_161_805_012e-1;
const LG6: f64 = 1.531_383_769_920_937_332e-1;
const LG7: f64 = 1.479_819_860_511_658_591e-1;

/// `ln x`: `x = 2^k m`, `m` in `[sqrt(1/2), sqrt(2))` from the bits (subnormals are
/// first scaled by `2^54`), `ln m = ln(1+f)` with `s = f/(2+f)` and fdlibm's
/// polynomial in `s^2`.
#[inline(always)]
pub(crate) fn ln(x: f64) -> f64 {
    let sub = x < f64::MIN_POSITIVE;
    let xs = if sub { x * TWO54 } else { x };
    // For non-negative finite xs: u = bits - SQRT_HALF_BITS + 2^63 without wrapping,
    // so u >> 52 = k + 2048 >= 0.
    let u = xs.to_bits().wrapping_add(SIGN.wrapping_sub(SQRT_HALF_BITS));
    let kb = u >> 52;
    let m = f64::from_bits((u & MANT).wrapping_add(SQRT_HALF_BITS));
    let dk = f64::from_bits(K_MAGIC_BITS | kb) - K_MAGIC;
    let dk = dk - if sub { 54.0 } else { 0.0 };

    let f = m - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let y = s * (hfsq + r) + dk * LN2_LO - hfsq + f + dk * LN2_HI;

    let y = if x == f64::INFINITY { x } else { y };
    let y = if x == 0.0 { f64::NEG_INFINITY } else { y };
    // Negative or NaN x fails the comparison.
    if x >= 0.0 {
        y
    } else {
        f64::NAN
    }
}

// ------------------------------------------------------------------------ sin_cos

const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
// pi/2 = P1 + P2 + P3 + P3T to ~150 bits (fdlibm's pio2_1, pio2_2, pio2_3, pio2_3t).
// P1, P2, P3 have 31, 32 and 28 significant bits: n*P1 and n*P2 are exact for
// |n| < 2^21, n*P1 for |n| < 2^22; beyond 2^21 the rounding of n*P2 (~1e-19) only
// matters within ~1e-13 of a multiple of pi/2.
const P1: f64 = 1.570_796_326_734_125_614_17;
const P2: f64 = 6.077_100_506_303_965_976_60e-11;
const P3: f64 = 2.022_266_248_711_166_455_80e-21;
const P3T: f64 = 8.478_427_660_368_899_569_97e-32;

// fdlibm k_sin.c / k_cos.c: minimax on [-pi/4, pi/4].
const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// Largest `|x|` accepted by [`sin_cos`]: `2^22`. Up to here `n = round(x 2/pi) < 2^22`,
/// so `n * P1` (31 significant bits) is exact and the reduction error is below
/// `1e-19` absolute; larger arguments give NaN.
pub(crate) const SIN_COS_MAX: f64 = 4_194_304.0;

/// `a + b = s + e` exactly (Knuth's TwoSum, no condition on the magnitudes). `const`
/// for the table of [`exp`], built with it.
#[inline(always)]
const fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    let e = (a - (s - bb)) + (b - bb);
    (s, e)
}

/// `(sin x, cos x)`: `x = n pi/2 + (y0 + y1)` with a branch-free double-double
/// Cody-Waite reduction (see [`SIN_COS_MAX`]),
/// fdlibm's kernels with the tail `y1`, quadrant by `n mod 4` from the bits of the
/// rounding sum, blended with bit masks.
#[inline(always)]
pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    let t = x * FRAC_2_PI + SHIFT;
    let n = t - SHIFT;
    let q = t.to_bits();

    // a - b - c exactly as a double-double, then the last (inexact) part.
    let a = x - n * P1;
    let (s, e) = two_sum(a, -(n * P2));
    let (s2, e2) = two_sum(s, -(n * P3));
    let tail = (e + e2) - n * P3T;
    let y0 = s2 + tail;
    let y1 = (s2 - y0) + tail;

    let z = y0 * y0;
    let w = z * z;
    // sin(y0 + y1), fdlibm __kernel_sin with iy = 1.
    let rs = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * y0;
    let sn = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * S1);
    // cos(y0 + y1), musl __cos.
    let rc = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let one_hz = 1.0 - hz;
    let cs = one_hz + (((1.0 - one_hz) - hz) + (z * rc - y0 * y1));

    // n mod 4 = 0: ( s,  c), 1: ( c, -s), 2: (-s, -c), 3: (-c,  s).
    let swap = (q & 1).wrapping_neg();
    let sb = sn.to_bits();
    let cb = cs.to_bits();
    let sin_b = ((sb & !swap) | (cb & swap)) ^ ((q & 2) << 62);
    let cos_b = ((cb & !swap) | (sb & swap)) ^ (((q.wrapping_add(1)) & 2) << 62);
    // The reduction turns -0 into +0: keep the sign of a zero argument.
    let sin = if x == 0.0 { x } else { f64::from_bits(sin_b) };
    let cos = f64::from_bits(cos_b);
    // Beyond SIN_COS_MAX (and for infinite or NaN x) the reduction is meaningless:
    // canonical NaN rather than a silently wrong value.
    let in_range = f64::from_bits(x.to_bits() & !SIGN) <= SIN_COS_MAX;
    if in_range {
        (sin, cos)
    } else {
        (f64::NAN, f64::NAN)
    }
}
