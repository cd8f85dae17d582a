//! One number type for one simulation and for `L` simulations in SIMD lanes.
//!
//! Code written once over [`Real`] serves both: instantiated with `f64` it is ordinary
//! scalar code (a [`branch!`](crate::branch) is a plain `if`, so an unselected branch is
//! never evaluated), instantiated with [`F64s<L>`] it evaluates `L` independent values
//! per operation (a branch some lanes take and others not computes both sides and
//! blends them lane by lane). Every lane of
//! an `F64s<L>` result is bitwise what the `f64` instantiation computes from that lane's
//! inputs, because both run the same IEEE operations in the same order and the
//! transcendental functions are this crate's kernels in both. This is simba's
//! `SimdRealField`/`SimdBool::if_else` pattern, cut down to what the project needs
//! (and written as a macro, for the reason [`branch!`](crate::branch) gives).
//!
//! Operators with an `f64` on the left (`2.0 * x`) cannot be promised by a trait on
//! `Self`; generic code that wants them states `where f64: Scalar<R>` (one bound that
//! implies all four), which both `f64` and `F64s<L>` satisfy.

use std::fmt::Debug;
use std::ops::{
    Add, AddAssign, BitAnd, BitOr, Div, DivAssign, Mul, MulAssign, Neg, Not, Sub, SubAssign,
};

use crate::isa::{Isa, Kernel};
use crate::kernels;
use crate::scalar;
use crate::vector::{F64s, Mask};

/// Per-lane truth values: `bool` for one simulation, [`Mask<L>`] for `L`.
pub trait Bool:
    Copy + Debug + PartialEq + Not<Output = Self> + BitAnd<Output = Self> + BitOr<Output = Self>
{
    /// Number of lanes.
    const LANES: usize;
    /// All lanes `b`.
    fn splat(b: bool) -> Self;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> bool) -> Self;
    /// Lane `i`.
    fn lane(self, i: usize) -> bool;
    /// Whether some lane is true.
    fn any(self) -> bool;
    /// Whether every lane is true.
    fn all(self) -> bool;
}

/// A number of one simulation (`f64`) or of `L` simulations at once ([`F64s<L>`]), with
/// the operations generated model code and the integrator use. See the module docs.
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + Default
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + AddAssign<f64>
    + SubAssign<f64>
    + MulAssign<f64>
    + DivAssign<f64>
{
    /// The per-lane truth values of comparisons.
    type Bool: Bool;
    /// One `T` per lane (`[T; 1]` or `[T; L]`), for what is inherently per lane.
    type PerLane<T>: AsRef<[T]> + AsMut<[T]>;
    /// Number of lanes.
    const LANES: usize;
    /// All lanes 0.
    const ZERO: Self;
    /// All lanes 1.
    const ONE: Self;

    /// All lanes `x`.
    fn splat(x: f64) -> Self;
    /// Lane `i` is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane `i`.
    fn lane(self, i: usize) -> f64;
    /// Sets lane `i` to `x`.
    fn set_lane(&mut self, i: usize, x: f64);
    /// One `f(i)` per lane.
    fn per_lane<T>(f: impl FnMut(usize) -> T) -> Self::PerLane<T>;

    /// `e^x` ([`crate::exp`] in every lane).
    fn exp(self) -> Self;
    /// `e^x` of `K` independent numbers at once, the same bits as [`Real::exp`] of each.
    /// `wanted[k]` says in which lanes `e^{x[k]}` is used: where no lane wants it, the
    /// result is `x[k]` itself (the generated code reads it nowhere then) and costs
    /// nothing. One throw (`f64`) packs its numbers into vectors of [`EXP_MANY_WIDTH`]
    /// lanes instead, so that the exps of its muscles cost a few vector exps.
    #[inline(always)]
    fn exp_many<const K: usize>(x: [Self; K], wanted: [Self::Bool; K]) -> [Self; K] {
        std::array::from_fn(|k| if wanted[k].any() { x[k].exp() } else { x[k] })
    }
    /// Natural logarithm ([`crate::ln`] in every lane).
    fn ln(self) -> Self;
    /// IEEE square root (correctly rounded).
    fn sqrt(self) -> Self;
    /// `(sin x, cos x)` ([`crate::sin_cos`] in every lane).
    fn sin_cos(self) -> (Self, Self);
    /// Sine ([`crate::sin`]).
    fn sin(self) -> Self {
        self.sin_cos().0
    }
    /// Cosine ([`crate::cos`]).
    fn cos(self) -> Self {
        self.sin_cos().1
    }
    /// `x^n` by repeated multiplication ([`crate::powi`]).
    fn powi(self, n: i32) -> Self;
    /// `|x|` (clears the sign bit).
    fn abs(self) -> Self;
    /// `if self > o { self } else { o }` per lane (NaN gives `o`).
    fn max(self, o: Self) -> Self;
    /// `if self < o { self } else { o }` per lane (NaN gives `o`).
    fn min(self, o: Self) -> Self;

    /// `self < o` per lane (false for NaN).
    fn lt(self, o: Self) -> Self::Bool;
    /// `self <= o` per lane (false for NaN).
    fn le(self, o: Self) -> Self::Bool;
    /// `self > o` per lane (false for NaN).
    fn gt(self, o: Self) -> Self::Bool;
    /// `self >= o` per lane (false for NaN).
    fn ge(self, o: Self) -> Self::Bool;
    /// `self == o` per lane (false for NaN; `-0 == 0`).
    fn eq_lanes(self, o: Self) -> Self::Bool;
    /// Finite (neither infinite nor NaN), per lane.
    fn is_finite(self) -> Self::Bool;

    /// `if m { if_true } else { if_false }` per lane, of two values already computed.
    fn select(m: Self::Bool, if_true: Self, if_false: Self) -> Self;
}

/// A number shared by every lane of `R` (an `f64`), or `R` itself: `S op R` for the four
/// operators, and [`Scalar::lift`] to make an `R` of it. Stated as `where f64: Scalar<R>`
/// by generic code that writes constants on the left (`1.0 - x`, `2.0 * x`), and as
/// `where S: Scalar<R>, R: Over<S>` by the generated model code over its parameters'
/// number type `S`: `f64` for a simulation, a dual number (`Dual<P>`, itself a `Scalar`
/// of `Dual<P>`) for derivatives with respect to the parameters.
pub trait Scalar<R>:
    Copy + Add<R, Output = R> + Sub<R, Output = R> + Mul<R, Output = R> + Div<R, Output = R>
{
    /// `self` as an `R` (every lane `self`).
    fn lift(self) -> R;
}

impl<R: Real> Scalar<R> for f64
where
    f64: Add<R, Output = R> + Sub<R, Output = R> + Mul<R, Output = R> + Div<R, Output = R>,
{
    #[inline(always)]
    fn lift(self) -> R {
        R::splat(self)
    }
}

/// `R op S` for the four operators, where `S` is a [`Scalar`] of `R`.
pub trait Over<S>:
    Sized
    + Add<S, Output = Self>
    + Sub<S, Output = Self>
    + Mul<S, Output = Self>
    + Div<S, Output = Self>
{
}

impl<R, S> Over<S> for R where
    R: Add<S, Output = R> + Sub<S, Output = R> + Mul<S, Output = R> + Div<S, Output = R>
{
}

impl Bool for bool {
    const LANES: usize = 1;
    #[inline(always)]
    fn splat(b: bool) -> Self {
        b
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> bool) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
}

impl<const L: usize> Bool for Mask<L> {
    const LANES: usize = L;
    #[inline(always)]
    fn splat(b: bool) -> Self {
        Mask::splat(b)
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> bool) -> Self {
        Mask::from_array(std::array::from_fn(f))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        Mask::lane(self, i)
    }
    #[inline(always)]
    fn any(self) -> bool {
        Mask::any(self)
    }
    #[inline(always)]
    fn all(self) -> bool {
        Mask::all(self)
    }
}

/// `x[k] = e^{x[k]}`, [`EXP_MANY_WIDTH`] at a time, at the CPU's instruction-set level.
///
/// Out of line: one call per model evaluation, and the model's kernels do not grow by
/// the vector code.
#[inline(never)]
fn exp_in_place(x: &mut [f64]) {
    struct ExpInPlace<'a>(&'a mut [f64]);
    impl Kernel for ExpInPlace<'_> {
        type Output = ();
        #[inline(always)]
        fn run(self) {
            for chunk in self.0.chunks_mut(EXP_MANY_WIDTH) {
                let v = F64s::<EXP_MANY_WIDTH>::from_fn(|l| chunk.get(l).copied().unwrap_or(0.0));
                let e = v.exp();
                for (l, o) in chunk.iter_mut().enumerate() {
                    *o = e.lane(l);
                }
            }
        }
    }
    Isa::current().run(ExpInPlace(x))
}

/// Lanes of the vectors [`Real::exp_many`] packs one throw's exps into: one `zmm`
/// register at the AVX-512 level, two `ymm` at AVX2, four `xmm` at the baseline.
pub const EXP_MANY_WIDTH: usize = 8;

impl Real for f64 {
    type Bool = bool;
    type PerLane<T> = [T; 1];
    const LANES: usize = 1;
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _i: usize, x: f64) {
        *self = x;
    }
    #[inline(always)]
    fn per_lane<T>(mut f: impl FnMut(usize) -> T) -> [T; 1] {
        [f(0)]
    }
    #[inline(always)]
    fn exp(self) -> Self {
        kernels::exp(self)
    }
    #[inline(always)]
    fn exp_many<const K: usize>(x: [f64; K], _wanted: [bool; K]) -> [f64; K] {
        // Every one is computed: a vector exp of EXP_MANY_WIDTH costs about what one
        // scalar exp does, so skipping the unwanted would save nothing.
        let mut out = x;
        exp_in_place(&mut out);
        out
    }
    #[inline(always)]
    fn ln(self) -> Self {
        kernels::ln(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        kernels::sin_cos(self)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> Self {
        scalar::powi(self, n)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::from_bits(self.to_bits() & !(1u64 << 63))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        if self > o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn eq_lanes(self, o: Self) -> bool {
        self == o
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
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

impl<const L: usize> Real for F64s<L> {
    type Bool = Mask<L>;
    type PerLane<T> = [T; L];
    const LANES: usize = L;
    const ZERO: Self = F64s([0.0; L]);
    const ONE: Self = F64s([1.0; L]);

    #[inline(always)]
    fn splat(x: f64) -> Self {
        F64s::splat(x)
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        F64s::from_fn(f)
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, x: f64) {
        self.0[i] = x;
    }
    #[inline(always)]
    fn per_lane<T>(f: impl FnMut(usize) -> T) -> [T; L] {
        std::array::from_fn(f)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        F64s::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        F64s::ln(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F64s::sqrt(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        F64s::sin_cos(self)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> Self {
        F64s::powi(self, n)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F64s::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        F64s::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        F64s::min(self, o)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Mask<L> {
        F64s::lt(self, o)
    }
    #[inline(always)]
    fn le(self, o: Self) -> Mask<L> {
        F64s::le(self, o)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Mask<L> {
        F64s::gt(self, o)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> Mask<L> {
        F64s::ge(self, o)
    }
    #[inline(always)]
    fn eq_lanes(self, o: Self) -> Mask<L> {
        F64s::eq_lanes(self, o)
    }
    #[inline(always)]
    fn is_finite(self) -> Mask<L> {
        // x − x is +0 for every finite x and NaN for ±∞ and NaN: one subtraction and
        // one comparison per lane, both packed.
        #[allow(clippy::eq_op)]
        let d = self - self;
        F64s::eq_lanes(d, F64s::splat(0.0))
    }
    #[inline(always)]
    fn select(m: Mask<L>, if_true: Self, if_false: Self) -> Self {
        m.select(if_true, if_false)
    }
}

/// `if m { a } else { b }` per lane, evaluating only what is needed, without closures:
/// for `f64` a plain `if`; for lanes `a` alone when every lane takes it, `b` alone when
/// none does, else both blended with [`Real::select`]. Each lane gets the bits it would
/// get alone, whichever way is taken. It passes no closure, so
/// that, expanded inside an `#[inline(always)]` function, the branches are compiled as
/// part of its caller (at the instruction set of [`crate::Isa::run`]).
///
/// `m` is a [`Bool`] (`bool` or [`Mask`]); `a` and `b` are [`Real`] expressions of one type.
#[macro_export]
macro_rules! branch {
    ($m:expr, $a:expr, $b:expr $(,)?) => {{
        let m = $m;
        if $crate::Bool::all(m) {
            $a
        } else if !$crate::Bool::any(m) {
            $b
        } else {
            $crate::Real::select(m, $a, $b)
        }
    }};
}
