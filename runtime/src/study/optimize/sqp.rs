//! A gradient-based search with inequality constraints: trust-region sequential
//! quadratic programming on the ℓ1 exact penalty (Fletcher's Sℓ1QP), with a damped BFGS
//! approximation of the Lagrangian's Hessian (Powell), for any objective that returns
//! its value, its constraints' violations and, at accepted points, the exact gradients
//! of both. It knows nothing of arms ([`super::arm`] poses the throw).
//!
//! Why this method: the throw's optimum lies on Table M3 limits (docs/optimisation.md),
//! so the constraints must be followed, not penalised away; its derivatives are exact
//! but cost several throws, so each one must go far; and the range is only piecewise
//! smooth (the release is the best of the 1 ms samples, a limit's margin is the smallest
//! over them), where a trust region keeps a quadratic model honest and a line search
//! along a kinked direction would not. The elastic subproblem (every constraint with its
//! own slack, priced at the penalty) is always feasible, so a step that cannot satisfy a
//! linearised limit still improves the merit function.
//!
//! Each iteration solves one QP ([`super::qp`]); a trial point costs one evaluation
//! (a plain throw), and an accepted one one gradient.

use super::qp::{Qp, QpError};

/// What a point costs to know: its value (to minimise) and how far it is past each
/// constraint (≥ 0; 0 where the constraint holds), in the constraint's own normalised
/// unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub value: f64,
    pub violation: Vec<f64>,
}

impl Sample {
    pub fn is_feasible(&self) -> bool {
        self.violation.iter().all(|&v| v == 0.0)
    }
}

/// First derivatives at a point: the value's gradient, and each constraint's value
/// c_j (≥ 0 is feasible) with its gradient.
#[derive(Debug, Clone, PartialEq)]
pub struct Gradient {
    pub value: Vec<f64>,
    pub constraints: Vec<f64>,
    pub constraint_gradients: Vec<Vec<f64>>,
}

/// A problem for [`minimize`].
pub trait Problem {
    fn dim(&self) -> usize;
    /// The sample at `x`; `None` where it cannot be evaluated (a failed throw).
    fn evaluate(&mut self, x: &[f64]) -> Option<Sample>;
    /// The derivatives at `x` (whose sample is `at`); `None` where there are none.
    fn gradient(&mut self, x: &[f64], at: &Sample) -> Option<Gradient>;
}

/// A linear constraint `coefficients · x ≥ bound`.
#[derive(Debug, Clone, PartialEq)]
pub struct Linear {
    pub coefficients: Vec<f64>,
    pub bound: f64,
}

/// Settings of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct SqpOptions {
    /// A typical change of each variable: the trust region and the Hessian's start are in
    /// these units.
    pub scale: Vec<f64>,
    /// The first trust radius, in scaled units (∞-norm).
    pub initial_radius: f64,
    /// Stop when the trust radius falls below this (scaled units).
    pub min_radius: f64,
    /// Stop when the quadratic model predicts less improvement than this (value units).
    pub f_tol: f64,
    /// The first penalty on a constraint's violation (value units per unit of violation);
    /// raised when the subproblem wants to stay past a linearised constraint.
    pub penalty: f64,
    /// The subproblem asks each constraint for at least this margin, so that the limit
    /// the iterates converge to is approached from the feasible side.
    pub constraint_margin: f64,
    /// Stop after this many evaluations, or this many gradients.
    pub max_evals: usize,
    pub max_gradients: usize,
}

impl SqpOptions {
    pub fn new(scale: Vec<f64>) -> SqpOptions {
        SqpOptions {
            scale,
            initial_radius: 1.0,
            min_radius: 1e-4,
            f_tol: 1e-7,
            penalty: 10.0,
            constraint_margin: 1e-6,
            max_evals: 1000,
            max_gradients: 100,
        }
    }
}

/// Why the search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum SqpStop {
    /// The model predicts less than `f_tol` of improvement in the trust region.
    Converged,
    /// The trust region shrank below `min_radius`.
    RadiusTooSmall,
    /// `max_evals` or `max_gradients` reached.
    Budget,
    /// The subproblem failed (reported with its reason).
    Subproblem,
}

/// One accepted iterate or the state after a rejected trial, for a progress line.
#[derive(Debug, Clone, Copy)]
pub struct SqpProgress {
    pub iteration: usize,
    pub evaluations: usize,
    pub gradients: usize,
    /// The value at the current iterate, and the best feasible value so far.
    pub value: f64,
    pub best_feasible: Option<f64>,
    pub radius: f64,
    pub accepted: bool,
}

/// The result of [`minimize`].
#[derive(Debug, Clone)]
pub struct SqpResult {
    /// The best feasible point met and its sample.
    pub best_feasible: Option<(Vec<f64>, Sample)>,
    /// The last iterate.
    pub last: (Vec<f64>, Sample),
    pub iterations: usize,
    pub evaluations: usize,
    pub gradients: usize,
    pub rejected: usize,
    pub stop: SqpStop,
    /// The subproblem's failure, if that stopped the search.
    pub subproblem_error: Option<QpError>,
    /// The final penalty.
    pub penalty: f64,
}

/// Why the search could not start.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SqpError {
    Input(String),
    /// The start cannot be evaluated or differentiated.
    Start(String),
}

impl std::fmt::Display for SqpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SqpError::Input(s) | SqpError::Start(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for SqpError {}

/// The largest penalty the steering rule goes to.
const MAX_PENALTY: f64 = 1e6;

/// ℓ1 merit: value + penalty × Σ violation.
fn merit(s: &Sample, penalty: f64) -> f64 {
    s.value + penalty * s.violation.iter().sum::<f64>()
}

/// The gradient of the Lagrangian f − Σ λ_j c_j, in scaled units.
fn lagrangian_gradient(g: &Gradient, lambda: &[f64], scale: &[f64]) -> Vec<f64> {
    (0..scale.len())
        .map(|i| {
            let mut v = g.value[i];
            for (j, l) in lambda.iter().enumerate() {
                v -= l * g.constraint_gradients[j][i];
            }
            v * scale[i]
        })
        .collect()
}

/// Minimise `problem` from `x0` within `lo ≤ x ≤ hi` and the `linear` constraints (which
/// `x0` must satisfy), keeping its own constraints by the ℓ1 penalty.
pub fn minimize(
    problem: &mut dyn Problem,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    linear: &[Linear],
    opts: &SqpOptions,
    progress: &mut dyn FnMut(&SqpProgress),
) -> Result<SqpResult, SqpError> {
    let n = problem.dim();
    if [x0.len(), lo.len(), hi.len(), opts.scale.len()]
        .iter()
        .any(|&l| l != n)
        || linear.iter().any(|l| l.coefficients.len() != n)
    {
        return Err(SqpError::Input(
            "the start, bounds, scales and linear constraints must have the problem's dimension"
                .into(),
        ));
    }
    if !opts.scale.iter().all(|&s| s.is_finite() && s > 0.0) {
        return Err(SqpError::Input("every scale must be > 0".into()));
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut x: Vec<f64> = x0
        .iter()
        .zip(lo.iter().zip(hi))
        .map(|(&v, (&l, &h))| v.clamp(l, h))
        .collect();
    if let Some(l) = linear
        .iter()
        .find(|l| dot(&l.coefficients, &x) < l.bound - 1e-12)
    {
        return Err(SqpError::Input(format!(
            "the start breaks a linear constraint ({:?} · x ≥ {})",
            l.coefficients, l.bound
        )));
    }
    let mut evaluations = 1;
    let mut sample = problem
        .evaluate(&x)
        .ok_or_else(|| SqpError::Start("the start cannot be evaluated".into()))?;
    let mut gradients = 1;
    let mut grad = problem
        .gradient(&x, &sample)
        .ok_or_else(|| SqpError::Start("the start has no gradient".into()))?;
    let m = grad.constraints.len();
    if sample.violation.len() != m || grad.constraint_gradients.len() != m {
        return Err(SqpError::Input(
            "the sample's violations and the gradient's constraints must match".into(),
        ));
    }
    let mut best_feasible = sample.is_feasible().then(|| (x.clone(), sample.clone()));
    let scale = &opts.scale;
    // B, the Lagrangian's Hessian in scaled units, starts as the identity and is rescaled
    // at the first update (Nocedal & Wright, eq. 6.20).
    let mut hessian = vec![0.0; n * n];
    for i in 0..n {
        hessian[i * n + i] = 1.0;
    }
    let mut first_update = true;
    let mut radius = opts.initial_radius;
    let mut penalty = opts.penalty;
    let mut iterations = 0;
    let mut rejected = 0;
    let mut subproblem_error = None;
    let stop = loop {
        if evaluations >= opts.max_evals || gradients >= opts.max_gradients {
            break SqpStop::Budget;
        }
        if radius < opts.min_radius {
            break SqpStop::RadiusTooSmall;
        }
        iterations += 1;
        // The elastic subproblem in (d, t): d the scaled step, t ≥ 0 one slack per
        // constraint, min ½ dᵀBd + ∇fᵀd + penalty Σ t subject to
        // c_j + ∇c_j·d + t_j ≥ margin, the bounds within the trust box, the linear rows.
        let dim = n + m;
        let scaled = |g: &[f64]| -> Vec<f64> { g.iter().zip(scale).map(|(a, s)| a * s).collect() };
        let grad_f = scaled(&grad.value);
        let grad_c: Vec<Vec<f64>> = grad
            .constraint_gradients
            .iter()
            .map(|g| scaled(g))
            .collect();
        let subproblem = |penalty: f64| -> Result<super::qp::QpSolution, QpError> {
            let mut h = vec![0.0; dim * dim];
            for i in 0..n {
                h[i * dim..i * dim + n].copy_from_slice(&hessian[i * n..(i + 1) * n]);
            }
            let mut c = grad_f.clone();
            c.extend(std::iter::repeat_n(penalty, m));
            let mut a = Vec::new();
            let mut b = Vec::new();
            let mut row = |coef: &[(usize, f64)], bound: f64| {
                let mut r = vec![0.0; dim];
                for &(k, v) in coef {
                    r[k] += v;
                }
                a.extend(r);
                b.push(bound);
            };
            for j in 0..m {
                let mut coef: Vec<(usize, f64)> = grad_c[j].iter().copied().enumerate().collect();
                coef.push((n + j, 1.0));
                row(&coef, opts.constraint_margin - grad.constraints[j]);
                row(&[(n + j, 1.0)], 0.0);
            }
            for i in 0..n {
                row(&[(i, 1.0)], ((lo[i] - x[i]) / scale[i]).max(-radius));
                row(&[(i, -1.0)], -((hi[i] - x[i]) / scale[i]).min(radius));
            }
            for l in linear {
                let coef: Vec<(usize, f64)> = l
                    .coefficients
                    .iter()
                    .zip(scale)
                    .enumerate()
                    .filter(|(_, (a, _))| **a != 0.0)
                    .map(|(i, (a, s))| (i, a * s))
                    .collect();
                row(&coef, l.bound - dot(&l.coefficients, &x));
            }
            Qp { n: dim, h, c, a, b }.solve(1e-10)
        };
        let slack = |s: &super::qp::QpSolution| s.x[n..].iter().sum::<f64>();
        // Steering the penalty (Byrd, Nocedal and Waltz): where the step stays past a
        // linearised constraint, compare with the least violation the trust region
        // allows (the subproblem at a far larger penalty) and raise the penalty until
        // the step removes at least half of what can be removed.
        let solved = subproblem(penalty).and_then(|mut sol| {
            let v0: f64 = (0..m)
                .map(|j| (opts.constraint_margin - grad.constraints[j]).max(0.0))
                .sum();
            if slack(&sol) > 1e-9 && penalty < MAX_PENALTY {
                if let Ok(least) = subproblem(MAX_PENALTY) {
                    let achievable = v0 - slack(&least);
                    while v0 - slack(&sol) < 0.5 * achievable && penalty < MAX_PENALTY {
                        penalty = (10.0 * penalty).min(MAX_PENALTY);
                        sol = subproblem(penalty)?;
                    }
                }
            }
            Ok(sol)
        });
        let sol = match solved {
            Ok(s) => s,
            Err(e) => {
                subproblem_error = Some(e);
                break SqpStop::Subproblem;
            }
        };
        let d = &sol.x[..n];
        let lambda: Vec<f64> = (0..m).map(|j| sol.multipliers[2 * j]).collect();
        // The predicted decrease of the ℓ1 model (without the margin, as the merit).
        let model_violation = |d: &[f64]| -> f64 {
            (0..m)
                .map(|j| (-(grad.constraints[j] + dot(&grad_c[j], d))).max(0.0))
                .sum()
        };
        let bd: Vec<f64> = (0..n)
            .map(|i| dot(&hessian[i * n..(i + 1) * n], d))
            .collect();
        let predicted = -dot(&grad_f, d) - 0.5 * dot(d, &bd)
            + penalty * (model_violation(&vec![0.0; n]) - model_violation(d));
        let step_norm = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if predicted < opts.f_tol {
            break SqpStop::Converged;
        }
        let trial: Vec<f64> = (0..n)
            .map(|i| (x[i] + d[i] * scale[i]).clamp(lo[i], hi[i]))
            .collect();
        evaluations += 1;
        let accepted = match problem.evaluate(&trial) {
            None => None,
            Some(s) => {
                if s.is_feasible()
                    && best_feasible
                        .as_ref()
                        .is_none_or(|(_, b)| s.value < b.value)
                {
                    best_feasible = Some((trial.clone(), s.clone()));
                }
                let actual = merit(&sample, penalty) - merit(&s, penalty);
                let ratio = actual / predicted;
                if ratio >= 0.1 {
                    Some((s, ratio))
                } else {
                    None
                }
            }
        };
        let accepted = match accepted {
            Some((s, ratio)) if gradients < opts.max_gradients => {
                gradients += 1;
                problem.gradient(&trial, &s).map(|g| (s, g, ratio))
            }
            _ => None,
        };
        let was_accepted = accepted.is_some();
        match accepted {
            None => {
                rejected += 1;
                radius = 0.5 * step_norm.min(radius);
            }
            Some((s, g, ratio)) => {
                // Damped BFGS on the Lagrangian with the new multipliers.
                let y: Vec<f64> = lagrangian_gradient(&g, &lambda, scale)
                    .iter()
                    .zip(lagrangian_gradient(&grad, &lambda, scale))
                    .map(|(a, b)| a - b)
                    .collect();
                let step: Vec<f64> = (0..n).map(|i| (trial[i] - x[i]) / scale[i]).collect();
                let sy = dot(&step, &y);
                if first_update && sy > 0.0 {
                    let gamma = dot(&y, &y) / sy;
                    for v in hessian.iter_mut() {
                        *v *= gamma;
                    }
                    first_update = false;
                }
                let bs: Vec<f64> = (0..n)
                    .map(|i| dot(&hessian[i * n..(i + 1) * n], &step))
                    .collect();
                let sbs = dot(&step, &bs);
                if sbs > 0.0 {
                    let theta = if sy >= 0.2 * sbs {
                        1.0
                    } else {
                        0.8 * sbs / (sbs - sy)
                    };
                    let r: Vec<f64> = (0..n)
                        .map(|i| theta * y[i] + (1.0 - theta) * bs[i])
                        .collect();
                    let sr = dot(&step, &r);
                    if sr > 0.0 {
                        for p in 0..n {
                            for q in 0..n {
                                hessian[p * n + q] += r[p] * r[q] / sr - bs[p] * bs[q] / sbs;
                            }
                        }
                    }
                }
                if ratio > 0.75 && step_norm > 0.9 * radius {
                    radius = (2.0 * radius).min(100.0);
                } else if ratio < 0.25 {
                    radius = 0.5 * step_norm;
                }
                x = trial;
                sample = s;
                grad = g;
            }
        }
        progress(&SqpProgress {
            iteration: iterations,
            evaluations,
            gradients,
            value: sample.value,
            best_feasible: best_feasible.as_ref().map(|(_, s)| s.value),
            radius,
            accepted: was_accepted,
        });
    };
    Ok(SqpResult {
        best_feasible,
        last: (x, sample),
        iterations,
        evaluations,
        gradients,
        rejected,
        stop,
        subproblem_error,
        penalty,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth problem from closures: f, ∇f, and the constraints c_j(x) ≥ 0 with theirs.
    struct Smooth<F, G> {
        n: usize,
        f: F,
        c: G,
        gradients: usize,
    }

    fn central(fun: &dyn Fn(&[f64]) -> f64, x: &[f64]) -> Vec<f64> {
        (0..x.len())
            .map(|i| {
                let h = 1e-6;
                let (mut a, mut b) = (x.to_vec(), x.to_vec());
                a[i] += h;
                b[i] -= h;
                (fun(&a) - fun(&b)) / (2.0 * h)
            })
            .collect()
    }

    impl<F: Fn(&[f64]) -> f64, G: Fn(&[f64]) -> Vec<f64>> Problem for Smooth<F, G> {
        fn dim(&self) -> usize {
            self.n
        }
        fn evaluate(&mut self, x: &[f64]) -> Option<Sample> {
            Some(Sample {
                value: (self.f)(x),
                violation: (self.c)(x).iter().map(|&c| (-c).max(0.0)).collect(),
            })
        }
        fn gradient(&mut self, x: &[f64], _: &Sample) -> Option<Gradient> {
            self.gradients += 1;
            let m = (self.c)(x).len();
            Some(Gradient {
                value: central(&|x| (self.f)(x), x),
                constraints: (self.c)(x),
                constraint_gradients: (0..m).map(|j| central(&|x| (self.c)(x)[j], x)).collect(),
            })
        }
    }

    fn run<F: Fn(&[f64]) -> f64, G: Fn(&[f64]) -> Vec<f64>>(
        f: F,
        c: G,
        x0: &[f64],
        lo: &[f64],
        hi: &[f64],
        linear: &[Linear],
    ) -> (SqpResult, usize) {
        let mut p = Smooth {
            n: x0.len(),
            f,
            c,
            gradients: 0,
        };
        let mut o = SqpOptions::new(vec![1.0; x0.len()]);
        o.constraint_margin = 1e-9;
        o.f_tol = 1e-12;
        o.min_radius = 1e-9;
        let r = minimize(&mut p, x0, lo, hi, linear, &o, &mut |_| {}).unwrap();
        let g = p.gradients;
        eprintln!(
            "{} gradients, {} evaluations, stop {:?}, best {:?}",
            g, r.evaluations, r.stop, r.best_feasible
        );
        (r, g)
    }

    #[test]
    fn two_active_nonlinear_constraints_from_an_infeasible_start() {
        // min (x−2)² + (y−1)² s.t. y ≥ x², x + y ≤ 2: the minimum is (1, 1), both active.
        let (r, gradients) = run(
            |x| (x[0] - 2.0).powi(2) + (x[1] - 1.0).powi(2),
            |x| vec![x[1] - x[0] * x[0], 2.0 - x[0] - x[1]],
            &[3.0, 0.0],
            &[-10.0, -10.0],
            &[10.0, 10.0],
            &[],
        );
        let (x, _) = r
            .best_feasible
            .clone()
            .unwrap_or_else(|| panic!("no feasible point: {r:?}"));
        assert!(
            (x[0] - 1.0).abs() < 1e-6 && (x[1] - 1.0).abs() < 1e-6,
            "{r:?}"
        );
        // The work, so that a regression in it shows: 7 gradients when written.
        assert!(gradients <= 10, "{gradients} gradients: {r:?}");
    }

    #[test]
    fn a_bound_cuts_the_rosenbrock_valley() {
        // min (1−x)² + 100 (y−x²)² with x ≤ 0.5: the minimum is (0.5, 0.25).
        let (r, gradients) = run(
            |x| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2),
            |_| vec![],
            &[-1.2, 1.0],
            &[-5.0, -5.0],
            &[0.5, 5.0],
            &[],
        );
        let (x, _) = r.best_feasible.clone().unwrap();
        assert!(
            (x[0] - 0.5).abs() < 1e-6 && (x[1] - 0.25).abs() < 1e-5,
            "{r:?}"
        );
        // 33 gradients when written.
        assert!(gradients <= 45, "{gradients} gradients: {r:?}");
    }

    #[test]
    fn a_linear_row_and_a_circle() {
        // max x + y on the unit disc with x − y ≥ 0.5: the point of the circle where
        // x − y = 0.5, x = (0.5 + √1.75)/2.
        let (r, _) = run(
            |x| -x[0] - x[1],
            |x| vec![1.0 - x[0] * x[0] - x[1] * x[1]],
            &[0.5, 0.0],
            &[-2.0, -2.0],
            &[2.0, 2.0],
            &[Linear {
                coefficients: vec![1.0, -1.0],
                bound: 0.5,
            }],
        );
        let (x, _) = r.best_feasible.clone().unwrap();
        let want = (0.5 + 1.75f64.sqrt()) / 2.0;
        assert!(
            (x[0] - want).abs() < 1e-6 && (x[1] - (want - 0.5)).abs() < 1e-6,
            "{r:?}"
        );
    }
}
