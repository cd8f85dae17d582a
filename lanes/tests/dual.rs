//! Forward-mode dual numbers: code written once over `Real` gives over `Dual<P>` the
//! values it gives over `f64`, bit for bit, and derivatives that agree with central
//! finite differences of the `f64` code and with closed forms.

use lanes::{Dual, Real, Scalar};

/// Marsaglia's xorshift64: deterministic and dependency-free.
use testkit::XorShift64 as XorShift;

/// A generic computation with every operation of `Real`: the operators with `Self` and
/// with `f64` on either side, the assigning forms, the functions, comparisons, `branch!`
/// and `select`. Smooth away from the kinks of `abs`, `max`, `min` and the branches.
fn model<R: Real>(x: R, y: R) -> R
where
    f64: Scalar<R>,
{
    let a = 2.0 * x - y / 3.0 + 1.5 - (0.5 - x * y) + 0.25 / (y * y + 2.0) + x * 0.75 - -y;
    let b = (x * 0.5).exp() + (y * y + 1.0).ln() - (x * x + y * y + 0.1).sqrt();
    let (s, c) = (x - 0.3 * y).sin_cos();
    let p = (x + 2.5).powi(3) - (y - 3.0).powi(-2) + x.powi(0) + y.powi(1) - (0.5 * x).powi(2);
    let q = (x - y).abs() + (x * y - 0.2).abs() - (1.0 + x).abs();
    let mut acc = a * s - b * c + p / (c + 2.0) + q;
    acc += x;
    acc -= y * 0.5;
    acc *= s * s + 0.5;
    acc /= c + 2.0;
    acc += 1.0;
    acc -= 0.125;
    acc *= 0.75;
    acc /= 1.5;
    let m = lanes::branch!(x.lt(y), acc * s, acc / (c + 3.0));
    let n = R::select(y.ge(R::ZERO), m.max(a), m.min(b));
    let o = lanes::branch!(x.le(R::splat(0.0)) | y.gt(R::ONE), n.sin(), n.cos());
    let e = lanes::branch!(
        x.eq_lanes(y) | !(x * 1e300).is_finite(),
        R::from_fn(|_| 7.0),
        R::default()
    );
    o * a + x.cos() * y.sin() - (1.0 - x) / (2.0 + y * y) + R::ONE.max(x).min(R::splat(1.5)) + e
}

/// `model` over `Dual<2>` with `x` and `y` the two directions.
fn model_dual(x: f64, y: f64) -> Dual<2> {
    model(Dual::variable(x, 0), Dual::variable(y, 1))
}

/// Equal bits, or both NaN (payloads of NaNs from plain operators are unspecified).
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// `|got - want| <= rel * |want|`.
fn close(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs()
}

/// Points away from every kink of `model` (checked by the finite differences agreeing).
fn smooth_points() -> Vec<(f64, f64)> {
    let mut pts = Vec::new();
    for &x in &[-1.3, -0.45, 0.35, 0.8, 1.2, 1.7, 2.3] {
        for &y in &[-1.2, -0.4, 0.55, 1.35, 2.1] {
            pts.push((x, y));
        }
    }
    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
    for _ in 0..200 {
        pts.push((rng.range(-2.0, 2.5), rng.range(-2.0, 2.5)));
    }
    pts
}

#[test]
fn the_value_is_the_f64_result_bit_for_bit() {
    const VALUES: [f64; 14] = [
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
        3.0,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
    ];
    let mut pts: Vec<(f64, f64)> = VALUES
        .iter()
        .flat_map(|&x| VALUES.iter().map(move |&y| (x, y)))
        .collect();
    pts.extend(smooth_points());
    for (x, y) in pts {
        let want = model(x, y);
        let got = model_dual(x, y).re;
        assert!(
            same(got, want),
            "model({x:e}, {y:e}): {got:e} over Dual, {want:e} over f64"
        );
    }
}

#[test]
fn derivatives_match_central_finite_differences() {
    const H: f64 = 1e-6;
    let mut worst: f64 = 0.0;
    for (x, y) in smooth_points() {
        let d = model_dual(x, y);
        let fd = [
            (model(x + H, y) - model(x - H, y)) / (2.0 * H),
            (model(x, y + H) - model(x, y - H)) / (2.0 * H),
        ];
        for k in 0..2 {
            // Relative to the derivative, but not below 1: a derivative near 0 is only
            // known to the finite difference's absolute error (~1e-10 here).
            let err = (d.eps[k] - fd[k]).abs() / d.eps[k].abs().max(1.0);
            worst = worst.max(err);
            assert!(
                err <= 1e-7,
                "d/d{} model({x}, {y}) = {:e} by duals, {:e} by differences",
                ["x", "y"][k],
                d.eps[k],
                fd[k]
            );
        }
    }
    println!("worst relative difference from central differences: {worst:e}");
}

#[test]
fn derivatives_of_the_functions_are_their_closed_forms() {
    let v = |x: f64| Dual::<1>::variable(x, 0);
    for &x in &[0.1, 0.7, 1.0, 2.5, 13.0, 300.0] {
        let (s, c) = lanes::sin_cos(x);
        // 1 * f'(x) and the like: exact, not merely close.
        assert_eq!(v(x).exp().eps[0], lanes::exp(x));
        assert_eq!(v(x).ln().eps[0], 1.0 / x);
        assert_eq!(v(x).sqrt().eps[0], 0.5 / x.sqrt());
        assert_eq!(v(x).sin().eps[0], c);
        assert_eq!(v(x).cos().eps[0], -s);
        assert_eq!(v(x).powi(3).eps[0], 3.0 * (x * x));
        assert_eq!(v(x).powi(1).eps[0], 1.0);
        assert_eq!(v(x).powi(0).eps[0], 0.0);
        assert!(close(v(x).powi(-2).eps[0], -2.0 / (x * x * x), 1e-15));
        assert!(close((1.0 / v(x)).eps[0], -1.0 / (x * x), 1e-15));
        assert_eq!((2.0 - v(x)).eps[0], -1.0);
        assert_eq!((v(x) * 3.0).eps[0], 3.0);
        assert_eq!((v(x) / 4.0).eps[0], 0.25);
        // Chain rule.
        assert!(close(v(x).sin().exp().eps[0], lanes::exp(s) * c, 1e-15));
        assert!(close((v(x) * v(x)).ln().eps[0], 2.0 / x, 1e-15));
    }
    // x^n at 0: the derivative by repeated multiplication, finite.
    assert_eq!(v(0.0).powi(1).eps[0], 1.0);
    assert_eq!(v(0.0).powi(2).eps[0], 0.0);
    assert_eq!(v(0.0).powi(0).eps[0], 0.0);
    // Two directions: product and quotient rules.
    let (x, y) = (Dual::<2>::variable(1.5, 0), Dual::<2>::variable(-0.4, 1));
    assert_eq!((x * y).eps, [-0.4, 1.5]);
    let q = x / y;
    assert!(close(q.eps[0], 1.0 / -0.4, 1e-15) && close(q.eps[1], -1.5 / (0.4 * 0.4), 1e-15));
    // A tangent that is not a unit vector scales the derivative.
    assert_eq!(
        Dual::new(0.7, [1.0, 2.0]).exp().eps,
        [lanes::exp(0.7), 2.0 * lanes::exp(0.7)]
    );
}

#[test]
fn abs_max_min_and_select_carry_the_derivatives_of_the_side_taken() {
    let a = Dual::new(-2.0, [1.0, -3.0]);
    let b = Dual::new(0.5, [4.0, 5.0]);
    assert_eq!(a.abs(), Dual::new(2.0, [-1.0, 3.0]));
    assert_eq!(b.abs(), b);
    assert_eq!(a.max(b), b);
    assert_eq!(b.max(a), b);
    assert_eq!(a.min(b), a);
    assert_eq!(Dual::select(true, a, b), a);
    assert_eq!(Dual::select(false, a, b), b);
    // NaN gives the other operand, as for f64.
    let nan = Dual::new(f64::NAN, [1.0, 1.0]);
    assert_eq!(nan.max(b), b);
    assert_eq!(nan.min(b), b);
    // The sign bit decides, as in the f64 code: -0 is negated too.
    assert_eq!(Dual::new(-0.0, [1.0, 0.0]).abs().eps, [-1.0, 0.0]);
    assert_eq!(Dual::new(-0.0, [1.0, 0.0]).abs().re.to_bits(), 0);
}

#[test]
fn comparisons_and_finiteness_look_at_the_value_only() {
    let a = Dual::new(1.0, [0.0, 9.0]);
    let b = Dual::new(1.0, [f64::NAN, f64::INFINITY]);
    assert!(a.eq_lanes(b) && a.le(b) && a.ge(b) && !a.lt(b) && !a.gt(b));
    assert_ne!(a, b); // PartialEq compares the derivatives too.
    assert!(b.is_finite());
    assert!(!Dual::<2>::constant(f64::INFINITY).is_finite());
    assert!(!Dual::<2>::constant(f64::NAN).eq_lanes(Dual::constant(f64::NAN)));
}

#[test]
fn constructors_and_lane_accessors() {
    assert_eq!(Dual::<3>::constant(2.5), Dual::new(2.5, [0.0; 3]));
    assert_eq!(Dual::<3>::variable(2.5, 1), Dual::new(2.5, [0.0, 1.0, 0.0]));
    assert_eq!(Dual::<3>::default(), Dual::new(0.0, [0.0; 3]));
    assert_eq!(Dual::<3>::ZERO, Dual::default());
    assert_eq!(Dual::<3>::ONE, Dual::constant(1.0));
    assert_eq!(<Dual<3> as Real>::LANES, 1);
    assert_eq!(<Dual<3> as Real>::splat(4.0), Dual::constant(4.0));
    assert_eq!(
        <Dual<3> as Real>::from_fn(|i| i as f64 + 4.0),
        Dual::constant(4.0)
    );
    let mut x = Dual::<3>::variable(2.5, 2);
    assert_eq!(x.lane(0), 2.5);
    x.set_lane(0, -1.0);
    assert_eq!(x, Dual::constant(-1.0));
    assert_eq!(<Dual<3> as Real>::per_lane(|i| i + 10), [10]);
    // No directions at all is a plain f64 in disguise.
    assert_eq!(
        model(Dual::<0>::constant(0.3), Dual::constant(-1.1)).re,
        model(0.3, -1.1)
    );
}

/// Explicit Euler for `y' = -k y`, written over `Real` like the integrator.
fn euler<R: Real>(k: R, y0: R, h: f64, steps: usize) -> R
where
    f64: Scalar<R>,
{
    let mut y = y0;
    for _ in 0..steps {
        y += h * (-k * y);
    }
    y
}

#[test]
fn sensitivities_of_a_time_stepping_loop() {
    // y_n = (1 - h k)^n y0: d/dk = -n h (1 - h k)^(n-1) y0, d/dy0 = (1 - h k)^n.
    let (k, y0, h, n) = (0.8, 2.0, 0.01, 250);
    let y = euler(Dual::<2>::variable(k, 0), Dual::variable(y0, 1), h, n);
    assert_eq!(y.re, euler(k, y0, h, n));
    let g: f64 = 1.0 - h * k;
    let dk = -(n as f64) * h * g.powi(n as i32 - 1) * y0;
    let dy0 = g.powi(n as i32);
    assert!(close(y.eps[0], dk, 1e-12), "{} vs {dk}", y.eps[0]);
    assert!(close(y.eps[1], dy0, 1e-12), "{} vs {dy0}", y.eps[1]);
}
