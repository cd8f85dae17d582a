//! `F64s<L>`: `L` independent `f64` values (lanes) handled as one number, so that
//! generated straight-line model code (right-hand side, Jacobian) instantiated over it
//! evaluates `L` simulations at once, with branches written as [`Mask::select`].
//!
//! [`Real`] is the number trait over `f64` and `F64s<L>` (with [`Bool`] over `bool` and
//! `Mask<L>`): code written once over it is the scalar code and the lane code, bit for
//! bit alike lane by lane. The generated arm model and the Rosenbrock driver are written
//! that way.
//!
//! [`Dual<P>`](Dual) is a third [`Real`]: a forward-mode dual number, one simulation's
//! value with its derivatives along `P` directions. Code written over `Real` (the
//! generated model code, the Rosenbrock stage arithmetic) instantiated over it computes
//! exact derivatives (the chain rule, no finite-difference step) alongside the values,
//! for sensitivities, with each value bitwise what the `f64` instantiation computes.
//!
//! # Vectorisation
//! Every operation is an `#[inline(always)]` loop over `0..L` on plain arrays; after
//! inlining LLVM unrolls and vectorises these loops (packed `pd` instructions: `xmm` on
//! the SSE2 baseline, `ymm`/`zmm` inside a [`Kernel`] run by [`Isa::run`] at the AVX2 or
//! AVX-512 level, or everywhere with `-C target-cpu=native`). The transcendental
//! functions are branch-free kernels of this crate (libm calls do not vectorise).
//!
//! # Determinism
//! Only IEEE `+ - * /`, `sqrt`, comparisons and integer bit operations on the
//! representation are used; never `mul_add`, and Rust never contracts to FMA. Each lane
//! of a result is therefore bitwise the same for every `L`, every target feature set
//! and equal to the scalar functions [`exp`], [`ln`], [`sin_cos`], [`sin`], [`cos`],
//! [`powi`] of this crate, which run the very same kernels. Scalar code that uses these
//! functions instead of `f64::exp` etc. reproduces a lane simulation bit for bit.
//! Exception: the sign and payload of a NaN produced by the plain operators may differ
//! (x86 propagates the first NaN operand and LLVM may commute operands); the crate's
//! functions return the canonical `f64::NAN` for every NaN result.
//!
//! # Accuracy (against std, which is glibc's correctly rounded-in-practice libm)
//! - [`exp`]: at most 1 ulp on `[-745.14, 709.79]`, subnormal results included;
//!   `exp(x) = inf` for `x > 709.782712893384`, `0` for `x < -745.1332191019412`,
//!   `exp(-inf) = 0`, `exp(inf) = inf`, `exp(NaN) = NaN`.
//! - [`ln`]: at most 1 ulp on all positive doubles including subnormals; `ln(0) = -inf`,
//!   `ln(inf) = inf`, `ln(x < 0) = NaN`.
//! - [`sin_cos`]: at most 1 ulp for `|x| <= 2^22 = 4194304` (the Cody-Waite reduction
//!   by `pi/2` split in four parts is exact there up to ~1e-19 absolute), NaN beyond
//!   that (rather than a silently inaccurate value) and for `±inf`, NaN; `sin(-0) = -0`.
//!   The model's angles (±10 rad) are far inside.
//!
//! The tests (`cargo test -p lanes -- --nocapture`) print the measured worst ulp errors.
//!
//! # Layout
//! `F64s<L>` is `#[repr(C, align(64))]`: a value never straddles a cache line, but its
//! size is rounded up to a multiple of 64 bytes (`F64s<1>`, `F64s<2>`, `F64s<4>` all take
//! 64 bytes). For scalar code use the `f64` functions, not `F64s<1>`.

mod dual;
mod isa;
mod kernels;
mod ops;
mod real;
mod scalar;
mod vector;

pub use dual::Dual;
pub use isa::{Isa, IsaError, Kernel, ISA_ENV};
pub use real::{Bool, Over, Real, Scalar, EXP_MANY_WIDTH};
pub use scalar::{cos, exp, ln, powi, sin, sin_cos};
pub use vector::{F64s, Mask};
