//! Forward-mode dual numbers: a value together with its derivatives along `P`
//! directions, as a [`Real`], so that code written over `Real` (generated model code,
//! the Rosenbrock stage arithmetic) computes exact derivatives for sensitivities.
//!
//! The value part of every operation is computed with exactly the `f64` operations, in
//! the same order, that `impl Real for f64` uses: code run over `Dual<P>` gives a `re`
//! bitwise equal to what the same code gives over `f64`, so adding derivatives to a
//! computation never changes its values. Only the derivative parts are new arithmetic
//! (the chain rule applied per operation; never `mul_add`, like the rest of the crate).
//!
//! Branches (`max`, `min`, comparisons, [`branch!`](crate::branch), `select`) decide on
//! `re` alone, as the `f64` code does, and carry the derivatives of the side taken: the
//! result is the derivative of the branch the value went through (at a tie or kink, of
//! whichever side the `f64` code picks there).

// The product and quotient rules are sums and products of the parts: the `Mul` and `Div`
// impls use other operators by nature, not by a typo.
#![allow(clippy::suspicious_arithmetic_impl)]

use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use crate::kernels;
use crate::real::Real;
use crate::scalar;

/// `x + Σ_k eps[k]·ε_k` with `ε_j ε_k = 0`: a value and its derivatives along `P`
/// directions.
///
/// Seed the inputs with [`Dual::variable`] (one direction per input of interest) or
/// [`Dual::new`] (a chosen tangent), the rest with [`Dual::constant`]; after running code
/// written over [`Real`], `re` is the `f64` result bit for bit and `eps[k]` its
/// derivative along direction `k`.
///
/// ```
/// use lanes::{Dual, Real};
/// let x = Dual::<2>::variable(0.5, 0);
/// let y = Dual::<2>::variable(2.0, 1);
/// let f = x * y + x.exp();
/// assert_eq!(f.re, 0.5 * 2.0 + lanes::exp(0.5));
/// assert_eq!(f.eps, [2.0 + lanes::exp(0.5), 0.5]);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const P: usize> {
    /// The value.
    pub re: f64,
    /// The derivatives of the value along the `P` directions.
    pub eps: [f64; P],
}

impl<const P: usize> Dual<P> {
    /// The value `re` with derivatives `eps`.
    #[inline(always)]
    pub const fn new(re: f64, eps: [f64; P]) -> Self {
        Dual { re, eps }
    }

    /// `x` with zero derivatives: something the result does not depend on through it.
    #[inline(always)]
    pub const fn constant(x: f64) -> Self {
        Dual {
            re: x,
            eps: [0.0; P],
        }
    }

    /// `x` as the independent variable of direction `k`: `eps[k] = 1`, the others 0.
    /// Panics if `k >= P`.
    #[inline(always)]
    pub const fn variable(x: f64, k: usize) -> Self {
        let mut eps = [0.0; P];
        eps[k] = 1.0;
        Dual { re: x, eps }
    }

    /// The value `re` with derivatives `eps[k] * d`: the chain rule through a function of
    /// one argument whose derivative at `self.re` is `d`.
    #[inline(always)]
    fn chain(self, re: f64, d: f64) -> Self {
        Dual {
            re,
            eps: map(self.eps, |e| e * d),
        }
    }
}

/// Zero with zero derivatives (written out: `[f64; P]` has no `Default` for a generic
/// `P`).
impl<const P: usize> Default for Dual<P> {
    #[inline(always)]
    fn default() -> Self {
        Dual::constant(0.0)
    }
}

/// `[f(a[0]), …, f(a[P-1])]`, a plain loop like the rest of the crate's arithmetic.
#[inline(always)]
fn map<const P: usize>(a: [f64; P], f: impl Fn(f64) -> f64) -> [f64; P] {
    let mut out = [0.0; P];
    for k in 0..P {
        out[k] = f(a[k]);
    }
    out
}

/// `[f(a[0], b[0]), …, f(a[P-1], b[P-1])]`.
#[inline(always)]
fn zip<const P: usize>(a: [f64; P], b: [f64; P], f: impl Fn(f64, f64) -> f64) -> [f64; P] {
    let mut out = [0.0; P];
    for k in 0..P {
        out[k] = f(a[k], b[k]);
    }
    out
}

// ------------------------------------------------------------------------ operators
//
// In each, `re` is the one f64 operation the f64 code performs, operands in the same
// order (so even which NaN propagates matches); the derivative rule follows.

impl<const P: usize> Add for Dual<P> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Dual {
            re: self.re + o.re,
            eps: zip(self.eps, o.eps, |a, b| a + b),
        }
    }
}

impl<const P: usize> Sub for Dual<P> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Dual {
            re: self.re - o.re,
            eps: zip(self.eps, o.eps, |a, b| a - b),
        }
    }
}

impl<const P: usize> Mul for Dual<P> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let (a, b) = (self.re, o.re);
        Dual {
            re: a * b,
            eps: zip(self.eps, o.eps, |da, db| da * b + a * db),
        }
    }
}

impl<const P: usize> Div for Dual<P> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        // (a/b)' = (a' - (a/b) b') / b: reuses the quotient, one division per direction.
        let q = self.re / o.re;
        let b = o.re;
        Dual {
            re: q,
            eps: zip(self.eps, o.eps, |da, db| (da - q * db) / b),
        }
    }
}

impl<const P: usize> Neg for Dual<P> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Dual {
            re: -self.re,
            eps: map(self.eps, |e| -e),
        }
    }
}

impl<const P: usize> Add<f64> for Dual<P> {
    type Output = Self;
    #[inline(always)]
    fn add(self, x: f64) -> Self {
        Dual {
            re: self.re + x,
            eps: self.eps,
        }
    }
}

impl<const P: usize> Sub<f64> for Dual<P> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, x: f64) -> Self {
        Dual {
            re: self.re - x,
            eps: self.eps,
        }
    }
}

impl<const P: usize> Mul<f64> for Dual<P> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, x: f64) -> Self {
        self.chain(self.re * x, x)
    }
}

impl<const P: usize> Div<f64> for Dual<P> {
    type Output = Self;
    #[inline(always)]
    fn div(self, x: f64) -> Self {
        // Dividing each derivative by x, not multiplying by 1/x: one rounding, not two.
        Dual {
            re: self.re / x,
            eps: map(self.eps, |e| e / x),
        }
    }
}

impl<const P: usize> Add<Dual<P>> for f64 {
    type Output = Dual<P>;
    #[inline(always)]
    fn add(self, d: Dual<P>) -> Dual<P> {
        Dual {
            re: self + d.re,
            eps: d.eps,
        }
    }
}

impl<const P: usize> Sub<Dual<P>> for f64 {
    type Output = Dual<P>;
    #[inline(always)]
    fn sub(self, d: Dual<P>) -> Dual<P> {
        Dual {
            re: self - d.re,
            eps: map(d.eps, |e| -e),
        }
    }
}

impl<const P: usize> Mul<Dual<P>> for f64 {
    type Output = Dual<P>;
    #[inline(always)]
    fn mul(self, d: Dual<P>) -> Dual<P> {
        Dual {
            re: self * d.re,
            eps: map(d.eps, |e| self * e),
        }
    }
}

impl<const P: usize> Div<Dual<P>> for f64 {
    type Output = Dual<P>;
    #[inline(always)]
    fn div(self, d: Dual<P>) -> Dual<P> {
        // (x/b)' = -(x/b) b' / b.
        let q = self / d.re;
        let b = d.re;
        Dual {
            re: q,
            eps: map(d.eps, |e| -q * e / b),
        }
    }
}

/// The assigning forms, each `*self = *self op o`: the same operations as the plain
/// operators (as `x op= y` is `x = x op y` for `f64`).
macro_rules! assign {
    ($OpAssign:ident, $op_assign:ident, $sym:tt) => {
        impl<const P: usize> $OpAssign for Dual<P> {
            #[inline(always)]
            fn $op_assign(&mut self, o: Self) {
                *self = *self $sym o;
            }
        }

        impl<const P: usize> $OpAssign<f64> for Dual<P> {
            #[inline(always)]
            fn $op_assign(&mut self, o: f64) {
                *self = *self $sym o;
            }
        }
    };
}

assign!(AddAssign, add_assign, +);
assign!(SubAssign, sub_assign, -);
assign!(MulAssign, mul_assign, *);
assign!(DivAssign, div_assign, /);

// ----------------------------------------------------------------------------- Real

/// One simulation (`LANES = 1`, `Bool = bool`, like `f64`) with derivatives.
///
/// Comparisons and [`Real::is_finite`] look at `re` only: the derivatives are not
/// inspected (a caller that needs finite derivatives checks `eps` itself). Lane
/// accessors see `re`; [`Real::splat`], [`Real::from_fn`] and [`Real::set_lane`] give
/// constants (zero derivatives).
/// A parameter over dual numbers is a number of the dual state's type as it is.
impl<const P: usize> crate::real::Scalar<Dual<P>> for Dual<P> {
    #[inline(always)]
    fn lift(self) -> Dual<P> {
        self
    }
}

impl<const P: usize> Real for Dual<P> {
    type Bool = bool;
    type PerLane<T> = [T; 1];
    const LANES: usize = 1;
    const ZERO: Self = Dual::constant(0.0);
    const ONE: Self = Dual::constant(1.0);

    #[inline(always)]
    fn splat(x: f64) -> Self {
        Dual::constant(x)
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        Dual::constant(f(0))
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self.re
    }
    /// Becomes the constant `x`: a value written from outside has no known derivative.
    #[inline(always)]
    fn set_lane(&mut self, _i: usize, x: f64) {
        *self = Dual::constant(x);
    }
    #[inline(always)]
    fn per_lane<T>(mut f: impl FnMut(usize) -> T) -> [T; 1] {
        [f(0)]
    }

    #[inline(always)]
    fn exp(self) -> Self {
        let e = kernels::exp(self.re);
        self.chain(e, e)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        let re = self.re;
        Dual {
            re: kernels::ln(re),
            eps: map(self.eps, |e| e / re),
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let s = f64::sqrt(self.re);
        // √ of an exact 0 that does not vary (a speed at rest, say) stays a constant
        // rather than getting 0·∞ = NaN derivatives.
        let d = 0.5 / s;
        Dual {
            re: s,
            eps: map(self.eps, |e| if e == 0.0 { 0.0 } else { e * d }),
        }
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = kernels::sin_cos(self.re);
        (
            self.chain(s, c),
            Dual {
                re: c,
                eps: map(self.eps, |e| -(e * s)),
            },
        )
    }
    /// `x^n` as [`crate::powi`]; derivative `n x^(n-1)`, with `x^(n-1)` by the same
    /// repeated multiplication (so it is finite at `x = 0` for `n >= 1`).
    #[inline(always)]
    fn powi(self, n: i32) -> Self {
        let p = scalar::powi(self.re, n);
        let d = match n {
            0 => 0.0,
            // n - 1 does not fit an i32: x^(n-1) = x^n / x.
            i32::MIN => n as f64 * (p / self.re),
            _ => n as f64 * scalar::powi(self.re, n - 1),
        };
        self.chain(p, d)
    }
    /// Clears the sign bit of `re` as the `f64` code does, and negates the derivatives
    /// where that flipped the sign (`re = -0` included: one-sided there).
    #[inline(always)]
    fn abs(self) -> Self {
        let bits = self.re.to_bits();
        let re = f64::from_bits(bits & !(1u64 << 63));
        let eps = if bits >> 63 == 1 {
            map(self.eps, |e| -e)
        } else {
            self.eps
        };
        Dual { re, eps }
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        if self.re > o.re {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        if self.re < o.re {
            self
        } else {
            o
        }
    }

    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self.re < o.re
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self.re <= o.re
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self.re > o.re
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self.re >= o.re
    }
    #[inline(always)]
    fn eq_lanes(self, o: Self) -> bool {
        self.re == o.re
    }
    /// Whether `re` is finite; the derivatives are not inspected.
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self.re)
    }
    #[inline(always)]
    fn select(m: bool, if_true: Self, if_false: Self) -> Self {
        if m {
            if_true
        } else {
            if_false
        }
    }
}
