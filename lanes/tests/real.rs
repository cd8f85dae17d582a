//! The number trait: code written once over `Real` gives, in every lane of `F64s<L>`, the
//! bits it gives over `f64`; `branch!` evaluates only the branches some lane takes; `max`
//! and `min` are exactly the selects the code generator writes them for.

use lanes::{Bool, F64s, Mask, Real, Scalar};

/// A small generic computation with every kind of operation the generated code uses.
fn sample<R: Real>(x: R, y: R) -> R
where
    f64: Scalar<R>,
{
    let a = 2.0 * x - y / 3.0 + 1.5;
    let b = (x * y).abs().sqrt() + (0.5 - x).exp() - (y.abs() + 1.0).ln();
    let (s, c) = (x * 0.7).sin_cos();
    let m = lanes::branch!(x.lt(y), a * s, b * c);
    let n = R::select(y.ge(R::ZERO), m.max(a), m.min(b));
    n.powi(2) + R::splat(0.25) * R::ONE - x.cos() * y.sin()
}

const VALUES: [f64; 12] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.3,
    -2.5,
    7.0,
    1e-300,
    -1e300,
    42.0,
    f64::INFINITY,
    f64::NAN,
];

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

#[test]
fn every_lane_computes_the_scalar_bits() {
    for (i, &x0) in VALUES.iter().enumerate() {
        let xs = F64s::<8>::from_fn(|l| VALUES[(i + l) % VALUES.len()]);
        let ys = F64s::<8>::from_fn(|l| VALUES[(i + 3 * l + 1) % VALUES.len()] - x0);
        let got = sample(xs, ys);
        for l in 0..8 {
            let want = sample(xs.lane(l), ys.lane(l));
            assert!(
                same(got.lane(l), want),
                "lane {l}: x = {}, y = {}: {} in lanes, {want} alone",
                xs.lane(l),
                ys.lane(l),
                got.lane(l)
            );
        }
    }
}

/// A value that counts how often it is evaluated.
fn counted<R: Real>(calls: &mut usize, x: f64) -> R {
    *calls += 1;
    R::splat(x)
}

#[test]
fn branch_over_f64_evaluates_only_the_branch_taken() {
    let (mut a, mut b) = (0, 0);
    let v: f64 = lanes::branch!(true, counted(&mut a, 1.0), counted(&mut b, 2.0));
    assert_eq!((v, a, b), (1.0, 1, 0));
    let v: f64 = lanes::branch!(false, counted(&mut a, 1.0), counted(&mut b, 2.0));
    assert_eq!((v, a, b), (2.0, 1, 1));
}

#[test]
fn branch_over_lanes_skips_a_branch_no_lane_takes_and_blends_otherwise() {
    let (mut a, mut b) = (0, 0);
    let all = Mask::<4>::splat(true);
    let v: F64s<4> = lanes::branch!(all, counted(&mut a, 1.0), counted(&mut b, 2.0));
    assert_eq!((v.to_array(), a, b), ([1.0; 4], 1, 0));
    let none = Mask::<4>::splat(false);
    let v: F64s<4> = lanes::branch!(none, counted(&mut a, 1.0), counted(&mut b, 2.0));
    assert_eq!((v.to_array(), a, b), ([2.0; 4], 1, 1));
    let m = Mask::<4>::from_array([true, false, false, true]);
    let v: F64s<4> = lanes::branch!(m, counted(&mut a, 1.0), counted(&mut b, 2.0));
    assert_eq!((v.to_array(), a, b), ([1.0, 2.0, 2.0, 1.0], 2, 2));
    assert!(Bool::any(m) && !Bool::all(m));
}

#[test]
fn max_and_min_are_the_selects_of_a_comparison() {
    // `if p < q { q } else { p }` and `if p < q { p } else { q }`, NaN and zeros included.
    for &p in &VALUES {
        for &q in &VALUES {
            let max = if p < q { q } else { p };
            let min = if p < q { p } else { q };
            assert!(same(Real::max(q, p), max), "max({q}, {p})");
            assert!(same(Real::min(p, q), min), "min({p}, {q})");
            let (pl, ql) = (F64s::<2>::splat(p), F64s::<2>::splat(q));
            assert!(same(Real::max(ql, pl).lane(1), max), "lanes max({q}, {p})");
            assert!(same(Real::min(pl, ql).lane(0), min), "lanes min({p}, {q})");
        }
    }
}

#[test]
fn finiteness_per_lane() {
    let x = F64s::<4>([1.0, f64::INFINITY, f64::NAN, -0.0]);
    assert_eq!(Real::is_finite(x).to_array(), [true, false, false, true]);
    assert!(Real::is_finite(-0.0f64) && !Real::is_finite(f64::NEG_INFINITY));
}
