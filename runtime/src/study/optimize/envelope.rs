//! How the optimised range moves with a number of the spec: the envelope theorem at an
//! optimum of the activation times.
//!
//! At an optimum `x*` of the range `L(x, p)` over the varied times `x`, with the Table M3
//! limits' margins `g_i(x, p) ≥ 0` as constraints, the Karush–Kuhn–Tucker conditions say
//! `∇ₓL + Σ λ_i ∇ₓg_i = 0` with `λ_i ≥ 0` on the active limits. Then, as the number `p`
//! changes and the times are re-optimised, the optimum's range changes by
//! `dL*/dp = ∂L/∂p + Σ λ_i ∂g_i/∂p` (the envelope theorem): one differentiated throw at
//! the optimum, with the times and `p` as directions, gives the sensitivity that
//! Chapter 5 of the thesis measured by re-optimising on grids at ±1 to 15 %.
//!
//! The multipliers are fitted, not taken from the search: non-negative least squares of
//! `∇ₓL + Σ λ_i ∇ₓg_i` over the limits within [`ACTIVE_FRACTION`] of their bound, so the
//! same computation serves an optimum from any search. What the fit leaves,
//! [`OptimumSensitivity::kkt_residual_m_per_s`], says how nearly `x*` is a KKT point: the
//! sensitivity is the envelope's only where it is small against
//! [`OptimumSensitivity::range_gradient_m_per_s`].

use model_spec::Model;
use rosenbrock::Rosenbrock;

use crate::model::generated::arm::Arm;
use crate::simulate::gradient::{simulate_with_gradient, GradientSteps, SpecNumber};
use crate::simulate::throw::{Limit, ThrowError};

/// A limit counts as active where its margin is below this fraction of its scale (1 rad
/// for a joint angle, the torque limit for a muscle torque). The gradient search ends
/// with active margins of about 1e-6 of theirs; an optimum from Nelder–Mead or a grid
/// sits less tightly on its limits.
pub const ACTIVE_FRACTION: f64 = 1e-3;

/// At most this many limits take part in the multipliers' fit (every subset of them is
/// tried): an optimum of a few times has at most as many active limits as times.
pub const MAX_ACTIVE: usize = 10;

/// An active limit at the optimum and its multiplier.
#[derive(Debug, Clone, PartialEq)]
pub struct ActiveLimit {
    pub limit: Limit,
    /// Its margin at the optimum, in its unit (rad, N·m).
    pub margin: f64,
    /// λ: the range gained per unit of the limit relaxed (m per rad, m per N·m).
    pub multiplier: f64,
}

/// The sensitivities of an optimum's range to spec numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimumSensitivity {
    /// Per spec number, dL*/dp: the range of the re-optimised throw per unit of the
    /// number (m per the number's unit).
    pub d_optimum: Vec<f64>,
    /// Per spec number, ∂L/∂p with the times held (m per unit).
    pub d_range_at_fixed_times: Vec<f64>,
    /// The limits within [`ACTIVE_FRACTION`] of their bound, with their multipliers
    /// (those the fit gives 0 included).
    pub active: Vec<ActiveLimit>,
    /// |∇ₓL + Σ λ_i ∇ₓg_i| over the varied times (m/s).
    pub kkt_residual_m_per_s: f64,
    /// |∇ₓL| over the varied times (m/s), the residual's scale.
    pub range_gradient_m_per_s: f64,
}

/// The sensitivities of the range of `model`'s throw, taken as the optimum over the
/// times named `varied` (as experiment files name them: `SE.on_s`), to each of `wrt`.
pub fn optimum_sensitivity(
    model: &Model,
    arm: &Arm,
    solver: &Rosenbrock,
    varied: &[String],
    wrt: &[SpecNumber],
) -> Result<OptimumSensitivity, ThrowError> {
    let g = simulate_with_gradient(
        model,
        arm.clone(),
        &model.schedule,
        solver,
        GradientSteps::Controlled,
        wrt,
    )?;
    let nt = g.times.len();
    // The varied times' positions among the schedule's (a name that is no time, such as
    // a `set:` variable, is not one of the KKT conditions' directions).
    let at: Vec<usize> = varied
        .iter()
        .filter_map(|v| g.times.iter().position(|t| &t.name == v))
        .collect();
    let grad_l: Vec<f64> = at
        .iter()
        .map(|&k| g.times[k].d_range_followed_m_per_s)
        .collect();
    let active: Vec<&crate::simulate::gradient::LimitMargin> = g
        .margins
        .iter()
        .filter(|m| m.margin < ACTIVE_FRACTION * limit_scale(model, &m.limit))
        .take(MAX_ACTIVE)
        .collect();
    let columns: Vec<Vec<f64>> = active
        .iter()
        .map(|m| at.iter().map(|&k| m.gradient[k]).collect())
        .collect();
    let (lambda, residual) = nonnegative_fit(&grad_l, &columns);
    let d_range_at_fixed_times: Vec<f64> = g.wrt.iter().map(|d| d.d_range_followed).collect();
    let d_optimum = (0..wrt.len())
        .map(|j| {
            d_range_at_fixed_times[j]
                + active
                    .iter()
                    .zip(&lambda)
                    .map(|(m, l)| l * m.gradient[nt + j])
                    .sum::<f64>()
        })
        .collect();
    Ok(OptimumSensitivity {
        d_optimum,
        d_range_at_fixed_times,
        active: active
            .iter()
            .zip(&lambda)
            .map(|(m, &multiplier)| ActiveLimit {
                limit: m.limit.clone(),
                margin: m.margin,
                multiplier,
            })
            .collect(),
        kkt_residual_m_per_s: residual,
        range_gradient_m_per_s: norm(&grad_l),
    })
}

/// 1 rad for a joint angle, the limit itself for a muscle torque.
fn limit_scale(model: &Model, limit: &Limit) -> f64 {
    match limit {
        Limit::MinAngle { .. } | Limit::MaxAngle { .. } => 1.0,
        Limit::Torque { muscle } => model
            .muscles
            .iter()
            .find(|m| &m.name == muscle)
            .map_or(1.0, |m| m.torque_limit_nm),
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// λ ≥ 0 minimising |b + Σ λ_i a_i| (each `a_i` one of `columns`), by least squares on
/// every subset of the columns (there are few), keeping the best whose λ are all
/// non-negative; and that smallest residual.
fn nonnegative_fit(b: &[f64], columns: &[Vec<f64>]) -> (Vec<f64>, f64) {
    let k = columns.len();
    let mut best = (vec![0.0; k], norm(b));
    for subset in 1u32..(1 << k) {
        let idx: Vec<usize> = (0..k).filter(|i| subset & (1 << i) != 0).collect();
        // Normal equations AᵀA λ = −Aᵀb over the subset.
        let n = idx.len();
        let mut m = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut r = nalgebra::DVector::<f64>::zeros(n);
        for (p, &i) in idx.iter().enumerate() {
            r[p] = -dot(&columns[i], b);
            for (q, &j) in idx.iter().enumerate() {
                m[(p, q)] = dot(&columns[i], &columns[j]);
            }
        }
        let Some(sol) = m.lu().solve(&r) else {
            continue;
        };
        if sol.iter().any(|&l| l < 0.0 || l.is_nan()) {
            continue;
        }
        let mut lambda = vec![0.0; k];
        for (p, &i) in idx.iter().enumerate() {
            lambda[i] = sol[p];
        }
        let res: Vec<f64> = (0..b.len())
            .map(|t| b[t] + (0..k).map(|i| lambda[i] * columns[i][t]).sum::<f64>())
            .collect();
        let res = norm(&res);
        if res < best.1 {
            best = (lambda, res);
        }
    }
    best
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_finds_the_multipliers_of_the_constraints_that_hold_the_optimum() {
        // ∇L = (1, 2) held by g₁ with ∇g₁ = (−1, 0) and g₂ with ∇g₂ = (0, −1): λ = (1, 2);
        // a third constraint pulling the wrong way gets λ = 0.
        let b = [1.0, 2.0];
        let cols = vec![vec![-1.0, 0.0], vec![0.0, -1.0], vec![1.0, 1.0]];
        let (lambda, res) = nonnegative_fit(&b, &cols);
        assert_eq!(lambda, vec![1.0, 2.0, 0.0]);
        assert_eq!(res, 0.0);
        // Not a KKT point: what no λ ≥ 0 can cancel is left.
        let (lambda, res) = nonnegative_fit(&[1.0, 0.0], &[vec![1.0, 0.0]]);
        assert_eq!(lambda, vec![0.0]);
        assert_eq!(res, 1.0);
    }
}
