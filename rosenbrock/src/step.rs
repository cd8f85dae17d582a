//! The arithmetic of one Rosenbrock step, written once over the number type
//! [`lanes::Real`]: `f64` for one solve, `lanes::F64s<L>` for `L` solves in SIMD lanes
//! (each with its own t and h). Stage assembly, the weighted error norm and the
//! dense-output coefficients are here; what is inherently per solve (the step control,
//! the starting step, the dense output at each solve's own sample times) works on `f64`
//! values of one solve.
//!
//! Every lane performs the operations of the `f64` code in the same order (Rust never
//! contracts `a * b + c` into a fused multiply-add, and `x * a` and `a * x` round alike),
//! including the skips of zero coefficients, so a lane's result is bitwise that of the
//! same solve run alone.

use lanes::{Bool, Real};

use crate::tableau::{DenseOutput, Tableau};

/// `x^y` for `x ≥ 0` (step-size factors), as `exp(y · ln x)` with the lanes crate's
/// kernels: within a few ulp of `f64::powf`, and the same bits on every CPU. glibc's
/// `pow`, which `powf` calls, picks an implementation by CPU (with FMA or without) that
/// can differ in the last bit, which would change step sizes, and so every number of a
/// throw, from one machine to the next. Edge cases as `powf`'s for `x` in `[0, ∞]` and
/// NaN: `0^y` is `0` (`y > 0`) or `∞` (`y < 0`), `∞^y` is `∞` or `0`, `1^y = 1` exactly.
pub(crate) fn pow(x: f64, y: f64) -> f64 {
    lanes::exp(y * lanes::ln(x))
}

/// `y += a · x`, one coefficient for all lanes.
#[inline(always)]
pub(crate) fn axpy<R: Real>(y: &mut [R], a: f64, x: &[R]) {
    for (yk, &xk) in y.iter_mut().zip(x) {
        *yk += xk * a;
    }
}

/// `y += a · x` with a coefficient per lane.
#[inline(always)]
fn axpy_lanes<R: Real>(y: &mut [R], a: R, x: &[R]) {
    for (yk, &xk) in y.iter_mut().zip(x) {
        *yk += a * xk;
    }
}

/// `y += a · x` in the lanes where `a` is non-zero; the others keep `y` (the `f64` code
/// skips a zero coefficient, and `0 · ∞` would otherwise give NaN).
#[inline(always)]
fn axpy_nonzero<R: Real>(y: &mut [R], a: R, x: &[R]) {
    let zero = a.eq_lanes(R::splat(0.0));
    if !zero.any() {
        axpy_lanes(y, a, x);
    } else if !zero.all() {
        for (yk, &xk) in y.iter_mut().zip(x) {
            *yk = R::select(zero, *yk, *yk + a * xk);
        }
    }
}

/// What a driver does for [`stages`] at each stage: evaluate f and solve with W.
///
/// A trait rather than two closures so that the lane driver's implementation, marked
/// `#[inline(always)]`, is compiled into its caller at the caller's instruction set
/// (`lanes::Isa::run`); a closure LLVM does not inline would be compiled for the baseline.
pub(crate) trait StageOps<R> {
    /// f at a stage point `(t, y)` into `f` (a lane driver may overwrite `y` in lanes
    /// that take no part).
    fn eval(&mut self, t: R, y: &mut [R], f: &mut [R]);
    /// Overwrites `v` with `W⁻¹ v`.
    fn solve(&mut self, v: &mut [R]);
}

/// Two closures, `(eval, solve)`, for the single solve.
impl<R, E: FnMut(R, &mut [R], &mut [R]), S: FnMut(&mut [R])> StageOps<R> for (E, S) {
    #[inline(always)]
    fn eval(&mut self, t: R, y: &mut [R], f: &mut [R]) {
        (self.0)(t, y, f)
    }
    #[inline(always)]
    fn solve(&mut self, v: &mut [R]) {
        (self.1)(v)
    }
}

/// The stages of one attempt of size `h` from `(t, y)`, each lane with its own `t` and
/// `h`: `u[i]` for `i < count`, then `y_new` (the last stage point when the method is
/// FSAL and all stages ran, else `y + Σ m_j u_j`), with f and the W solves of `ops`.
/// `ft` is ∂f/∂t (`None` for an autonomous system). Returns the number of f evaluations.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn stages<R: Real, V: AsRef<[R]> + AsMut<[R]>>(
    tab: &Tableau,
    same_point: &[bool],
    count: usize,
    t: R,
    h: R,
    y: &[R],
    f0: &[R],
    ft: Option<&[R]>,
    u: &mut [V],
    y_stage: &mut [R],
    f_stage: &mut [R],
    y_new: &mut [R],
    ops: &mut impl StageOps<R>,
) -> usize {
    let mut evals = 0;
    for i in 0..count {
        if i > 0 && !same_point[i] {
            y_stage.copy_from_slice(y);
            for j in 0..i {
                let a = tab.a[i][j];
                if a != 0.0 {
                    axpy(y_stage, a, u[j].as_ref());
                }
            }
            ops.eval(t + h * tab.c[i], y_stage, f_stage);
            evals += 1;
        }
        let (done, rest) = u.split_at_mut(i);
        let ui = rest[0].as_mut();
        ui.copy_from_slice(if i == 0 { f0 } else { f_stage });
        for (j, uj) in done.iter().enumerate() {
            let cm = tab.c_mat[i][j];
            if cm != 0.0 {
                // cm / h underflows to zero for enormous h: skipped as a zero coefficient.
                axpy_nonzero(ui, R::splat(cm) / h, uj.as_ref());
            }
        }
        if let Some(ft) = ft {
            if tab.d[i] != 0.0 {
                axpy_lanes(ui, h * tab.d[i], ft);
            }
        }
        ops.solve(ui);
    }
    if tab.fsal && count == tab.stages {
        // The last stage point is y_new; copying it makes the f reuse exact.
        y_new.copy_from_slice(y_stage);
    } else {
        y_new.copy_from_slice(y);
        for j in 0..count {
            let m = tab.m[j];
            if m != 0.0 {
                axpy(y_new, m, u[j].as_ref());
            }
        }
    }
    evals
}

/// `sqrt(mean_k (x_k / (atol_k + rtol_k · max(|a_k|, |b_k|)))²)`: Hairer's weighted RMS
/// norm, per lane.
#[inline(always)]
pub(crate) fn weighted_rms<R: Real>(atol: &[f64], rtol: &[f64], x: &[R], a: &[R], b: &[R]) -> R {
    let mut sum = R::splat(0.0);
    for k in 0..x.len() {
        let sk = a[k].abs().max(b[k].abs()) * rtol[k] + atol[k];
        let r = x[k] / sk;
        sum += r * r;
    }
    (sum / x.len() as f64).sqrt()
}

/// The weighted RMS norm of the error estimate `Σ e_j u_j` of the last attempt (into
/// `err`), measured against `y` and `y_new`; a non-finite norm counts as infinite.
#[inline(always)]
pub(crate) fn error_norm<R: Real, V: AsRef<[R]>>(
    tab: &Tableau,
    u: &[V],
    err: &mut [R],
    y: &[R],
    y_new: &[R],
    atol: &[f64],
    rtol: &[f64],
) -> R {
    err.fill(R::splat(0.0));
    for (j, uj) in u.iter().enumerate().take(tab.stages) {
        let e = tab.e[j];
        if e != 0.0 {
            axpy(err, e, uj.as_ref());
        }
    }
    let norm = weighted_rms(atol, rtol, err, y, y_new);
    R::select(norm.is_finite(), norm, R::splat(f64::INFINITY))
}

/// The dense-output coefficients of the stage form: `q_r = Σ_j H_rj u_j` for the
/// tableau's rows, zero for the rest.
#[inline(always)]
pub(crate) fn stage_coefficients<R: Real, V: AsRef<[R]>, W: AsMut<[R]>>(
    tab: &Tableau,
    u: &[V],
    q: &mut [W],
) {
    let DenseOutput::Stages { rows, h: coef } = &tab.dense else {
        unreachable!("Hermite output has no stage coefficients")
    };
    for (r, q) in q.iter_mut().enumerate() {
        let q = q.as_mut();
        q.fill(R::splat(0.0));
        if r >= *rows {
            continue;
        }
        for (j, uj) in u.iter().enumerate().take(tab.stages) {
            let c = coef[r][j];
            if c != 0.0 {
                axpy(q, c, uj.as_ref());
            }
        }
    }
}

/// Cubic Hermite dense output through `(t, y, f0)` and `(t + h, y_new, f1)`, as the
/// coefficients of [`dense_value`] (one solve, over `f64` or dual numbers).
pub(crate) fn hermite_coefficients<R: Real>(
    h: f64,
    y: &[R],
    y_new: &[R],
    f0: &[R],
    f1: &[R],
    q: &mut [&mut [R]; 3],
) {
    for k in 0..y.len() {
        let delta = y_new[k] - y[k];
        q[0][k] = f0[k] * h - delta;
        q[1][k] = delta * 2.0 - f0[k] * h - f1[k] * h;
        q[2][k] = R::splat(0.0);
    }
}

/// The dense-output value at `θ = (t_s − t)/h` of an accepted step from `y` to `y_new`
/// with coefficients `q` (one solve, over `f64` or dual numbers):
/// `(1−θ) y + θ (y_new + (1−θ)(q0 + θ (q1 + θ q2)))`.
pub(crate) fn dense_value<R: Real>(th: f64, y: &[R], y_new: &[R], q: [&[R]; 3], out: &mut [R]) {
    let th1 = 1.0 - th;
    for k in 0..y.len() {
        out[k] = y[k] * th1 + (y_new[k] + (q[0][k] + (q[1][k] + q[2][k] * th) * th) * th1) * th;
    }
}

/// The tolerance arrays of a solve of dimension `n`: (atol, rtol) per component.
pub(crate) fn tolerances(o: &crate::options::Options, atol: &mut [f64], rtol: &mut [f64]) {
    for k in 0..atol.len() {
        atol[k] = o.atol.at(k);
        rtol[k] = o.rtol.at(k);
    }
}

/// Hairer's starting step (Hairer, Nørsett & Wanner, *Solving ODEs I*, II.4), first half:
/// the probe step `h0` (an explicit Euler step whose estimate is about 1 % of the
/// tolerance) and `d1`, from `y` and `f0` at the piece start. `zeros` is a zero vector.
pub(crate) fn starting_probe(
    atol: &[f64],
    rtol: &[f64],
    y: &[f64],
    f0: &[f64],
    zeros: &[f64],
    cap: f64,
) -> (f64, f64) {
    let d0 = weighted_rms(atol, rtol, y, y, zeros);
    let d1 = weighted_rms(atol, rtol, f0, y, zeros);
    // A tolerance far below a component's f can make d1 overflow and h0 vanish; fall
    // back to a millionth of the piece then.
    let fallback = 1e-6 * cap;
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    }
    .min(cap);
    (if h0 > 0.0 { h0 } else { fallback }, d1)
}

/// Second half of the starting step: from `d2`, the weighted norm of `f(t + h0, y +
/// h0 f0) − f0` divided by `h0`, a step whose local error estimate of a method of order
/// `order` is about 1 % of the tolerance, capped at 100 `h0` and at `cap`.
pub(crate) fn starting_step(h0: f64, d1: f64, d2: f64, cap: f64, order: u32) -> f64 {
    let fallback = 1e-6 * cap;
    if !d2.is_finite() {
        return h0;
    }
    let dm = d1.max(d2);
    let p = f64::from(order);
    let h1 = if dm <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        pow(0.01 / dm, 1.0 / (p + 1.0))
    };
    let h = (100.0 * h0).min(h1).min(cap);
    if h > 0.0 {
        h
    } else {
        fallback
    }
}

#[cfg(test)]
mod pow_tests {
    use super::pow;

    #[test]
    fn pow_is_close_to_powf_and_keeps_its_edge_cases() {
        for &x in &[1e-300, 1e-12, 0.003, 0.5, 0.999, 1.0, 1.5, 7.0, 1e10, 1e300] {
            for &y in &[-0.5, -0.2, -1.0 / 6.0, 0.2, 0.25, 1.0 / 3.0] {
                let (got, want) = (pow(x, y), f64::powf(x, y));
                // The rounding of y · ln x is amplified by |y ln x| (up to 345 here).
                let bound = 4e-16 * (1.0 + (y * x.ln()).abs());
                assert!(
                    ((got - want) / want).abs() < bound,
                    "{x}^{y}: {got} against powf's {want}"
                );
            }
        }
        assert_eq!(pow(1.0, -0.2), 1.0);
        assert_eq!(pow(0.0, 0.2), 0.0);
        assert_eq!(pow(0.0, -0.2), f64::INFINITY);
        assert_eq!(pow(f64::INFINITY, 0.2), f64::INFINITY);
        assert_eq!(pow(f64::INFINITY, -0.2), 0.0);
        assert!(pow(f64::NAN, 0.2).is_nan());
    }
}
