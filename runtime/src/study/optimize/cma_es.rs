//! CMA-ES (Hansen's covariance matrix adaptation evolution strategy, as in "The CMA
//! Evolution Strategy: A Tutorial", 2016, with its default settings) in ask/tell form: the
//! caller asks for a population, evaluates it however it likes (the arm: all of it at
//! once, in SIMD lanes and on threads) and tells the results back. Ranking uses
//! [`Eval`]'s order (feasible points by value, then the others by violation), so the
//! limits are handled as Nelder–Mead's feasibility-first rule handles them.
//!
//! Reproducible: the normal samples come from a seeded SplitMix64 stream (the
//! workspace's, `testkit`) by Box–Muller,
//! the eigendecomposition is a fixed cyclic Jacobi sweep, and nothing depends on the
//! order in which the caller evaluates the points.

use testkit::SplitMix64;

use super::nelder_mead::Eval;

/// A standard normal draw (Box–Muller, the cosine branch only: one draw per two
/// uniforms, so that the stream's use never depends on how many were asked before).
fn normal(rng: &mut SplitMix64) -> f64 {
    let u1 = 1.0 - rng.next_f64(); // (0, 1]
    let u2 = rng.next_f64();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The strategy's state. Coordinates are the caller's, divided by `scale`.
#[derive(Debug, Clone)]
pub struct CmaEs {
    n: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
    scale: Vec<f64>,
    mean: Vec<f64>,
    sigma: f64,
    /// Covariance C (row-major), its eigenvectors B (columns) and √eigenvalues D.
    cov: Vec<f64>,
    basis: Vec<f64>,
    sqrt_eig: Vec<f64>,
    p_sigma: Vec<f64>,
    p_c: Vec<f64>,
    generation: usize,
    rng: SplitMix64,
    /// The last population asked, in scaled coordinates (y = B D z per point).
    asked: Vec<Vec<f64>>,
}

impl CmaEs {
    /// A strategy around `mean` (caller's units) with step `sigma` times `scale` per
    /// coordinate, `lambda` points a generation (≥ 2), seeded by `seed`.
    pub fn new(mean: &[f64], scale: &[f64], sigma: f64, lambda: usize, seed: u64) -> CmaEs {
        let n = mean.len();
        assert!(n >= 1 && scale.len() == n && lambda >= 2 && sigma > 0.0);
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let total: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / total).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let nf = n as f64;
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        let mut identity = vec![0.0; n * n];
        for i in 0..n {
            identity[i * n + i] = 1.0;
        }
        CmaEs {
            n,
            lambda,
            mu,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
            scale: scale.to_vec(),
            mean: mean.iter().zip(scale).map(|(m, s)| m / s).collect(),
            sigma,
            cov: identity.clone(),
            basis: identity,
            sqrt_eig: vec![1.0; n],
            p_sigma: vec![0.0; n],
            p_c: vec![0.0; n],
            generation: 0,
            rng: SplitMix64(seed),
            asked: Vec::new(),
        }
    }

    pub fn population(&self) -> usize {
        self.lambda
    }

    pub fn generation(&self) -> usize {
        self.generation
    }

    /// The step size times the largest axis of the distribution, in units of `scale`.
    pub fn spread(&self) -> f64 {
        self.sigma * self.sqrt_eig.iter().fold(0.0f64, |a, &d| a.max(d))
    }

    /// The mean, in the caller's units.
    pub fn mean(&self) -> Vec<f64> {
        self.mean
            .iter()
            .zip(&self.scale)
            .map(|(m, s)| m * s)
            .collect()
    }

    /// The next generation's points, in the caller's units.
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        let n = self.n;
        self.asked = (0..self.lambda)
            .map(|_| {
                let z: Vec<f64> = (0..n).map(|_| normal(&mut self.rng)).collect();
                (0..n)
                    .map(|i| {
                        (0..n)
                            .map(|j| self.basis[i * n + j] * self.sqrt_eig[j] * z[j])
                            .sum()
                    })
                    .collect()
            })
            .collect();
        self.asked
            .iter()
            .map(|y| {
                (0..n)
                    .map(|i| (self.mean[i] + self.sigma * y[i]) * self.scale[i])
                    .collect()
            })
            .collect()
    }

    /// The evaluations of the points of the last [`CmaEs::ask`], in its order.
    pub fn tell(&mut self, evals: &[Eval]) {
        let (n, mu) = (self.n, self.mu);
        assert_eq!(
            evals.len(),
            self.asked.len(),
            "one evaluation per point asked"
        );
        let mut order: Vec<usize> = (0..evals.len()).collect();
        // Stable: ties keep the order asked.
        order.sort_by(|&a, &b| rank(&evals[a], &evals[b]));
        let y_w: Vec<f64> = (0..n)
            .map(|i| {
                (0..mu)
                    .map(|k| self.weights[k] * self.asked[order[k]][i])
                    .sum()
            })
            .collect();
        for i in 0..n {
            self.mean[i] += self.sigma * y_w[i];
        }
        // C^{-1/2} y_w = B D^{-1} Bᵀ y_w.
        let bt_y: Vec<f64> = (0..n)
            .map(|j| (0..n).map(|i| self.basis[i * n + j] * y_w[i]).sum::<f64>() / self.sqrt_eig[j])
            .collect();
        let c_inv_sqrt_y: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| self.basis[i * n + j] * bt_y[j]).sum())
            .collect();
        let cs = (self.c_sigma * (2.0 - self.c_sigma) * self.mu_eff).sqrt();
        for i in 0..n {
            self.p_sigma[i] = (1.0 - self.c_sigma) * self.p_sigma[i] + cs * c_inv_sqrt_y[i];
        }
        self.generation += 1;
        let ps_norm = self.p_sigma.iter().map(|v| v * v).sum::<f64>().sqrt();
        let decay = 1.0 - (1.0 - self.c_sigma).powi(2 * self.generation as i32);
        let h_sigma = ps_norm / decay.sqrt() / self.chi_n < 1.4 + 2.0 / (n as f64 + 1.0);
        let cc = (self.c_c * (2.0 - self.c_c) * self.mu_eff).sqrt();
        for i in 0..n {
            self.p_c[i] = (1.0 - self.c_c) * self.p_c[i] + if h_sigma { cc * y_w[i] } else { 0.0 };
        }
        let delta = if h_sigma {
            0.0
        } else {
            self.c_c * (2.0 - self.c_c)
        };
        for p in 0..n {
            for q in 0..n {
                let rank_mu: f64 = (0..mu)
                    .map(|k| self.weights[k] * self.asked[order[k]][p] * self.asked[order[k]][q])
                    .sum();
                self.cov[p * n + q] = (1.0 - self.c_1 - self.c_mu + self.c_1 * delta)
                    * self.cov[p * n + q]
                    + self.c_1 * self.p_c[p] * self.p_c[q]
                    + self.c_mu * rank_mu;
            }
        }
        self.sigma *= ((self.c_sigma / self.d_sigma) * (ps_norm / self.chi_n - 1.0)).exp();
        let (basis, eig) = jacobi_eigen(&self.cov, n);
        self.basis = basis;
        self.sqrt_eig = eig.iter().map(|&e| e.max(1e-300).sqrt()).collect();
    }
}

/// Eval's total order: feasible by value, then infeasible by violation, NaN last.
pub fn rank(a: &Eval, b: &Eval) -> std::cmp::Ordering {
    match (a.is_feasible(), b.is_feasible()) {
        (true, true) => a.value.total_cmp(&b.value),
        (true, false) => std::cmp::Ordering::Less,
        (false, true) => std::cmp::Ordering::Greater,
        (false, false) => a.violation.total_cmp(&b.violation),
    }
}

/// Eigenvectors (columns of the returned row-major matrix) and eigenvalues of the
/// symmetric n × n matrix `a`, by cyclic Jacobi rotations: a fixed sequence of
/// operations, so the same matrix gives the same bits everywhere.
fn jacobi_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut m = a.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _sweep in 0..50 {
        let off: f64 = (0..n)
            .flat_map(|p| (0..n).filter(move |&q| q != p).map(move |q| (p, q)))
            .map(|(p, q)| m[p * n + q] * m[p * n + q])
            .sum();
        let diag: f64 = (0..n).map(|i| m[i * n + i] * m[i * n + i]).sum();
        if off <= 1e-30 * diag {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = m[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (m[q * n + q] - m[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (mkp, mkq) = (m[k * n + p], m[k * n + q]);
                    m[k * n + p] = c * mkp - s * mkq;
                    m[k * n + q] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[p * n + k], m[q * n + k]);
                    m[p * n + k] = c * mpk - s * mqk;
                    m[q * n + k] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let eig = (0..n).map(|i| m[i * n + i]).collect();
    (v, eig)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(
        f: &dyn Fn(&[f64]) -> Eval,
        x0: &[f64],
        lambda: usize,
        seed: u64,
        gens: usize,
    ) -> (CmaEs, Vec<f64>, f64) {
        let mut es = CmaEs::new(x0, &vec![1.0; x0.len()], 0.5, lambda, seed);
        let mut best = (x0.to_vec(), f64::INFINITY);
        for _ in 0..gens {
            let pop = es.ask();
            let evals: Vec<Eval> = pop.iter().map(|x| f(x)).collect();
            for (x, e) in pop.iter().zip(&evals) {
                if e.is_feasible() && e.value < best.1 {
                    best = (x.clone(), e.value);
                }
            }
            es.tell(&evals);
        }
        (es, best.0, best.1)
    }

    #[test]
    fn the_eigendecomposition_reconstructs_the_matrix() {
        let a = [4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 1.0];
        let (v, e) = jacobi_eigen(&a, 3);
        for p in 0..3 {
            for q in 0..3 {
                let back: f64 = (0..3).map(|k| v[p * 3 + k] * e[k] * v[q * 3 + k]).sum();
                assert!((back - a[p * 3 + q]).abs() < 1e-12, "{p},{q}: {back}");
            }
        }
    }

    #[test]
    fn an_ill_conditioned_ellipsoid_is_solved() {
        // Σ 10^(6 i/(n−1)) x_i²: the covariance must learn a condition number of 1e6.
        let f = |x: &[f64]| {
            Eval::feasible(
                x.iter()
                    .enumerate()
                    .map(|(i, v)| 10f64.powf(6.0 * i as f64 / 4.0) * v * v)
                    .sum(),
            )
        };
        let (_, x, v) = run(&f, &[1.0; 5], 16, 7, 300);
        assert!(v < 1e-10, "{v} at {x:?}");
    }

    #[test]
    fn rosenbrock_in_four_dimensions() {
        let f = |x: &[f64]| {
            Eval::feasible(
                x.windows(2)
                    .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
                    .sum(),
            )
        };
        let (_, x, v) = run(&f, &[0.0; 4], 16, 3, 400);
        assert!(v < 1e-8, "{v} at {x:?}");
    }

    #[test]
    fn the_same_seed_gives_the_same_search_and_another_seed_another() {
        let f = |x: &[f64]| Eval::feasible(x.iter().map(|v| (v - 0.3).powi(2)).sum());
        let (a, xa, _) = run(&f, &[1.0; 3], 8, 11, 20);
        let (b, xb, _) = run(&f, &[1.0; 3], 8, 11, 20);
        let (c, _, _) = run(&f, &[1.0; 3], 8, 12, 20);
        assert_eq!(a.mean(), b.mean());
        assert_eq!(xa, xb);
        assert_ne!(a.mean(), c.mean());
    }

    #[test]
    fn infeasible_points_rank_after_feasible_ones() {
        // min x on x ≥ 1 (violation 1 − x): the search must end at the constraint.
        let f = |x: &[f64]| {
            if x[0] >= 1.0 {
                Eval::feasible(x[0] + x[1] * x[1])
            } else {
                Eval {
                    value: x[0],
                    violation: 1.0 - x[0],
                }
            }
        };
        let (_, x, v) = run(&f, &[3.0, 1.0], 8, 5, 200);
        assert!((x[0] - 1.0).abs() < 1e-4 && v < 1.0 + 1e-4, "{v} at {x:?}");
    }
}
