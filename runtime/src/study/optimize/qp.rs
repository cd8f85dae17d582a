//! A small dense convex quadratic programme, the subproblem of [`super::sqp`]:
//!
//! minimise ½ xᵀ H x + cᵀ x subject to A x ≥ b,
//!
//! with H symmetric positive semi-definite and H + Aᵀ D A positive definite for every
//! positive diagonal D (true when every variable has a bound among the rows, as the SQP's
//! subproblems have). Solved by Mehrotra's primal–dual interior-point method on the
//! normal equations, factored by Cholesky: a few dozen variables and rows, where an
//! active-set method's bookkeeping would be the larger part of the code. No crate was
//! taken: the well-kept QP solvers (Clarabel, OSQP) are sparse, conic and far larger than
//! this problem needs, and their builds would cost CI more than the solve.

/// A QP in the form above; `h` and `a` row-major (`h`: n × n, `a`: m × n).
#[derive(Debug, Clone)]
pub struct Qp {
    pub n: usize,
    pub h: Vec<f64>,
    pub c: Vec<f64>,
    pub a: Vec<f64>,
    pub b: Vec<f64>,
}

/// The solution: the point and one multiplier (≥ 0) per row.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    pub x: Vec<f64>,
    pub multipliers: Vec<f64>,
    pub iterations: usize,
}

/// Why no solution.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum QpError {
    /// The normal equations lost positive definiteness (H not convex, or a variable free).
    NotConvex,
    /// No convergence in the iteration limit: the rows are inconsistent, or badly scaled.
    NoConvergence,
}

impl std::fmt::Display for QpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            QpError::NotConvex => write!(f, "the QP is not strictly convex on its rows"),
            QpError::NoConvergence => write!(f, "the QP did not converge (inconsistent rows?)"),
        }
    }
}

impl std::error::Error for QpError {}

/// In-place Cholesky factor (lower) of the n × n matrix `m`; `false` if not positive
/// definite.
fn cholesky(m: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = m[j * n + j];
        for k in 0..j {
            d -= m[j * n + k] * m[j * n + k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        m[j * n + j] = d;
        for i in j + 1..n {
            let mut s = m[i * n + j];
            for k in 0..j {
                s -= m[i * n + k] * m[j * n + k];
            }
            m[i * n + j] = s / d;
        }
    }
    true
}

/// Solves L Lᵀ x = r in place.
fn cholesky_solve(l: &[f64], n: usize, r: &mut [f64]) {
    for i in 0..n {
        let mut s = r[i];
        for k in 0..i {
            s -= l[i * n + k] * r[k];
        }
        r[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = r[i];
        for k in i + 1..n {
            s -= l[k * n + i] * r[k];
        }
        r[i] = s / l[i * n + i];
    }
}

/// The largest α ≤ 1 with v + α dv ≥ 0 (v > 0), scaled back by 0.995 when it binds.
fn step_to_boundary(v: &[f64], dv: &[f64]) -> f64 {
    let mut alpha: f64 = 1.0;
    for (&x, &d) in v.iter().zip(dv) {
        if d < 0.0 {
            alpha = alpha.min(-0.995 * x / d);
        }
    }
    alpha
}

impl Qp {
    pub fn rows(&self) -> usize {
        self.b.len()
    }

    fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n..(i + 1) * self.n]
    }

    /// Solves to a relative tolerance of about `tol` (residuals and complementarity).
    pub fn solve(&self, tol: f64) -> Result<QpSolution, QpError> {
        let (n, m) = (self.n, self.rows());
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let scale = 1.0
            + self
                .c
                .iter()
                .chain(&self.b)
                .fold(0.0f64, |a, &v| a.max(v.abs()));
        let mut x = vec![0.0; n];
        let mut s: Vec<f64> = (0..m)
            .map(|i| (dot(self.row(i), &x) - self.b[i]).max(1.0))
            .collect();
        let mut z = vec![1.0; m];
        let mut normal = vec![0.0; n * n];
        for iteration in 1..=200 {
            // Residuals: r_d = H x + c − Aᵀ z, r_p = A x − s − b.
            let mut r_d: Vec<f64> = (0..n)
                .map(|i| dot(&self.h[i * n..(i + 1) * n], &x) + self.c[i])
                .collect();
            for i in 0..m {
                for (r, &a) in r_d.iter_mut().zip(self.row(i)) {
                    *r -= a * z[i];
                }
            }
            let r_p: Vec<f64> = (0..m)
                .map(|i| dot(self.row(i), &x) - s[i] - self.b[i])
                .collect();
            let mu = if m == 0 { 0.0 } else { dot(&s, &z) / m as f64 };
            let worst = |v: &[f64]| v.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
            if worst(&r_d) <= tol * scale && worst(&r_p) <= tol * scale && mu <= tol * scale {
                return Ok(QpSolution {
                    x,
                    multipliers: z,
                    iterations: iteration - 1,
                });
            }
            // The normal matrix H + Aᵀ (Z/S) A, factored once for both directions.
            normal.copy_from_slice(&self.h);
            for i in 0..m {
                let w = z[i] / s[i];
                let row = self.row(i);
                for p in 0..n {
                    if row[p] == 0.0 {
                        continue;
                    }
                    for q in 0..n {
                        normal[p * n + q] += w * row[p] * row[q];
                    }
                }
            }
            if !cholesky(&mut normal, n) {
                return Err(QpError::NotConvex);
            }
            // One Newton direction for the complementarity target r_c (per row).
            let direction = |r_c: &[f64]| -> (Vec<f64>, Vec<f64>, Vec<f64>) {
                let mut rhs: Vec<f64> = r_d.iter().map(|v| -v).collect();
                for i in 0..m {
                    let w = (r_c[i] - z[i] * r_p[i]) / s[i];
                    for (r, &a) in rhs.iter_mut().zip(self.row(i)) {
                        *r += a * w;
                    }
                }
                cholesky_solve(&normal, n, &mut rhs);
                let dx = rhs;
                let ds: Vec<f64> = (0..m).map(|i| dot(self.row(i), &dx) + r_p[i]).collect();
                let dz: Vec<f64> = (0..m).map(|i| (r_c[i] - z[i] * ds[i]) / s[i]).collect();
                (dx, ds, dz)
            };
            // Predictor (affine scaling), then Mehrotra's centring and corrector.
            let affine: Vec<f64> = (0..m).map(|i| -s[i] * z[i]).collect();
            let (_, ds_a, dz_a) = direction(&affine);
            let alpha_a = step_to_boundary(&s, &ds_a).min(step_to_boundary(&z, &dz_a));
            let mu_a = (0..m)
                .map(|i| (s[i] + alpha_a * ds_a[i]) * (z[i] + alpha_a * dz_a[i]))
                .sum::<f64>()
                / m.max(1) as f64;
            let sigma = if mu > 0.0 { (mu_a / mu).powi(3) } else { 0.0 };
            let target: Vec<f64> = (0..m)
                .map(|i| -s[i] * z[i] + sigma * mu - ds_a[i] * dz_a[i])
                .collect();
            let (dx, ds, dz) = direction(&target);
            let alpha = step_to_boundary(&s, &ds).min(step_to_boundary(&z, &dz));
            for (v, d) in x.iter_mut().zip(&dx) {
                *v += alpha * d;
            }
            for (v, d) in s.iter_mut().zip(&ds) {
                *v += alpha * d;
            }
            for (v, d) in z.iter_mut().zip(&dz) {
                *v += alpha * d;
            }
            if !x.iter().chain(&s).chain(&z).all(|v| v.is_finite()) {
                return Err(QpError::NoConvergence);
            }
        }
        Err(QpError::NoConvergence)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bounds lo ≤ x ≤ hi as rows.
    fn boxed(n: usize, lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
        let mut a = vec![0.0; 2 * n * n];
        let mut b = vec![0.0; 2 * n];
        for i in 0..n {
            a[(2 * i) * n + i] = 1.0;
            b[2 * i] = lo;
            a[(2 * i + 1) * n + i] = -1.0;
            b[2 * i + 1] = -hi;
        }
        (a, b)
    }

    #[test]
    fn an_unconstrained_minimum_inside_the_box_is_the_newton_point() {
        // ½ (2x² + y²) − 2x − y: minimum (1, 1), inside [−5, 5]².
        let (a, b) = boxed(2, -5.0, 5.0);
        let qp = Qp {
            n: 2,
            h: vec![2.0, 0.0, 0.0, 1.0],
            c: vec![-2.0, -1.0],
            a,
            b,
        };
        let s = qp.solve(1e-12).unwrap();
        assert!(
            (s.x[0] - 1.0).abs() < 1e-9 && (s.x[1] - 1.0).abs() < 1e-9,
            "{s:?}"
        );
        assert!(s.multipliers.iter().all(|&z| z < 1e-9), "{s:?}");
    }

    #[test]
    fn an_active_row_gets_its_kkt_multiplier() {
        // min ½ (x² + y²) s.t. x + y ≥ 2: x = y = 1, multiplier 1.
        let (mut a, mut b) = boxed(2, -10.0, 10.0);
        a.extend([1.0, 1.0]);
        b.push(2.0);
        let qp = Qp {
            n: 2,
            h: vec![1.0, 0.0, 0.0, 1.0],
            c: vec![0.0, 0.0],
            a,
            b,
        };
        let s = qp.solve(1e-12).unwrap();
        assert!(
            (s.x[0] - 1.0).abs() < 1e-8 && (s.x[1] - 1.0).abs() < 1e-8,
            "{s:?}"
        );
        assert!((s.multipliers[4] - 1.0).abs() < 1e-8, "{s:?}");
    }

    #[test]
    fn a_linear_objective_ends_on_the_box_corner() {
        // H = 0 is allowed when the rows bound every variable: min −x − 2y on [0, 1]².
        let (a, b) = boxed(2, 0.0, 1.0);
        let qp = Qp {
            n: 2,
            h: vec![0.0; 4],
            c: vec![-1.0, -2.0],
            a,
            b,
        };
        let s = qp.solve(1e-12).unwrap();
        assert!(
            (s.x[0] - 1.0).abs() < 1e-8 && (s.x[1] - 1.0).abs() < 1e-8,
            "{s:?}"
        );
        // The upper bounds' multipliers are the objective's slopes.
        assert!((s.multipliers[1] - 1.0).abs() < 1e-7 && (s.multipliers[3] - 2.0).abs() < 1e-7);
    }

    #[test]
    fn a_free_direction_without_curvature_is_reported() {
        let qp = Qp {
            n: 2,
            h: vec![1.0, 0.0, 0.0, 0.0],
            c: vec![0.0, -1.0],
            a: vec![1.0, 0.0],
            b: vec![0.0],
        };
        assert_eq!(qp.solve(1e-12).unwrap_err(), QpError::NotConvex);
    }
}
