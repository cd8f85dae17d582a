//! Lagrange's equations of a planar serial chain of N rigid segments, pinned at the
//! origin, in relative joint angles (docs/model.md, "Rigid-body chain").
//!
//! T and V are built as expressions and the equations come out of symbolic
//! differentiation: M_ij = ∂²T/∂θ̇_i∂θ̇_j, and the velocity terms
//! Σ_jk ∂M_ij/∂θ_k θ̇_j θ̇_k − ∂T/∂θ_i. Nothing here assumes N = 3.
//!
//! One geometric identity is used when T is built, not left to the simplifier: the unit
//! vectors u_a = (cos φ_a, −sin φ_a) along which the segments' points move satisfy
//! u_a·u_b = cos(φ_a − φ_b), and φ_a − φ_b is a sum of joint angles. Without it T would
//! carry sin²+cos² pairs the simplifier cannot see, and M would be several times larger.

use crate::expr::{Arena, Id, Sym};

/// Symbols of one segment's inertial parameters.
#[derive(Debug, Clone, Copy)]
pub struct SegmentSyms {
    /// kg
    pub mass: Id,
    /// m
    pub length: Id,
    /// m, from the proximal joint
    pub cm: Id,
    /// kg·m², about the CM
    pub inertia: Id,
}

/// The chain's equations as expressions of (θ, θ̇) and parameters.
#[derive(Debug, Clone)]
pub struct ChainEquations {
    /// Mass matrix M(θ), row-major N×N (symmetric).
    pub mass: Vec<Id>,
    /// Velocity terms: Σ_jk ∂M_ij/∂θ_k θ̇_j θ̇_k − ∂T/∂θ_i.
    pub velocity: Vec<Id>,
    /// Gravity terms ∂V/∂θ_i.
    pub gravity: Vec<Id>,
    /// Kinetic energy (J).
    pub kinetic: Id,
    /// Potential energy (J), zero at shoulder height.
    pub potential: Id,
}

/// `theta[i]`, `omega[i]`: the joint angle and velocity symbols.
pub fn chain_equations(
    a: &mut Arena,
    segs: &[SegmentSyms],
    gravity: Id,
    theta: &[Sym],
    omega: &[Sym],
) -> ChainEquations {
    let n = segs.len();
    let th: Vec<Id> = theta.iter().map(|&s| a.sym(s)).collect();
    let om: Vec<Id> = omega.iter().map(|&s| a.sym(s)).collect();

    // Absolute angular velocities φ̇_a = θ̇_0 + … + θ̇_a, absolute angles likewise.
    let mut phi = Vec::with_capacity(n);
    let mut phi_dot = Vec::with_capacity(n);
    for i in 0..n {
        phi.push(a.sum(th[..=i].iter().copied()));
        phi_dot.push(a.sum(om[..=i].iter().copied()));
    }

    // The lever of point G_i along segment a: L_a for a < i, d_i for a = i.
    let lever = |s: &[SegmentSyms], i: usize, k: usize| if k < i { s[k].length } else { s[i].cm };

    // T = Σ_i ½ m_i Σ_a Σ_b l_ia l_ib φ̇_a φ̇_b cos(φ_a − φ_b) + ½ I_i φ̇_i².
    let half = a.num(0.5);
    let mut kinetic_terms = Vec::new();
    for i in 0..n {
        for p in 0..=i {
            for q in 0..=i {
                let lp = lever(segs, i, p);
                let lq = lever(segs, i, q);
                let coef = a.mul(lp, lq);
                let coef = a.mul(segs[i].mass, coef);
                let vel = a.mul(phi_dot[p], phi_dot[q]);
                let rel = if p > q {
                    a.sum(th[q + 1..=p].iter().copied())
                } else {
                    a.sum(th[p + 1..=q].iter().copied())
                };
                let c = a.cos(rel);
                let t = a.mul(coef, vel);
                let t = a.mul(t, c);
                kinetic_terms.push(a.mul(half, t));
            }
        }
        let w2 = a.powi(phi_dot[i], 2);
        let t = a.mul(segs[i].inertia, w2);
        kinetic_terms.push(a.mul(half, t));
    }
    let kinetic = a.sum(kinetic_terms);
    let kinetic = a.collect_sums(kinetic);

    // V = Σ_i m_i g y(G_i), y(G_i) = Σ_{a<i} L_a cos φ_a + d_i cos φ_i.
    let mut potential_terms = Vec::new();
    for i in 0..n {
        for k in 0..=i {
            let c = a.cos(phi[k]);
            let h = a.mul(lever(segs, i, k), c);
            let mg = a.mul(segs[i].mass, gravity);
            potential_terms.push(a.mul(mg, h));
        }
    }
    let potential = a.sum(potential_terms);
    let potential = a.collect_sums(potential);

    // Lagrange: d/dt ∂T/∂θ̇ − ∂T/∂θ + ∂V/∂θ = Q.
    let dt_domega: Vec<Id> = omega.iter().map(|&w| a.diff(kinetic, w)).collect();
    let mut mass = vec![a.num(0.0); n * n];
    for i in 0..n {
        for j in 0..n {
            let m = a.diff(dt_domega[i], omega[j]);
            mass[i * n + j] = a.collect_sums(m);
        }
    }
    let mut velocity = Vec::with_capacity(n);
    let mut gravity_terms = Vec::with_capacity(n);
    for i in 0..n {
        let mut terms = Vec::new();
        for j in 0..n {
            for (k, &theta_k) in theta.iter().enumerate() {
                let dm = a.diff(mass[i * n + j], theta_k);
                let w = a.mul(om[j], om[k]);
                terms.push(a.mul(dm, w));
            }
        }
        let dt_dtheta = a.diff(kinetic, theta[i]);
        terms.push(a.neg(dt_dtheta));
        let v = a.sum(terms);
        velocity.push(a.collect_sums(v));
        let g = a.diff(potential, theta[i]);
        gravity_terms.push(a.collect_sums(g));
    }
    // Only sines and cosines of single joint angles remain (one sin_cos call each).
    let tidy = |a: &mut Arena, e: Id| {
        let e = a.expand_trig(e);
        a.collect_sums(e)
    };
    ChainEquations {
        mass: mass.into_iter().map(|e| tidy(a, e)).collect(),
        velocity: velocity.into_iter().map(|e| tidy(a, e)).collect(),
        gravity: gravity_terms.into_iter().map(|e| tidy(a, e)).collect(),
        kinetic: tidy(a, kinetic),
        potential: tidy(a, potential),
    }
}

/// The LDLᵀ factors of a symmetric positive definite N×N matrix (row-major), unrolled.
///
/// The mass matrix is solved numerically from its symbolic entries rather than inverted
/// symbolically: an unrolled N³/6 factorisation shared by f and by every column of the
/// Jacobian, where a symbolic inverse (cofactors over the determinant) grows factorially
/// with N and gives no sharing between the Jacobian's columns. LDLᵀ rather than Cholesky:
/// no square roots, and 1/D_j is formed once so the solves only multiply.
///
/// Measured (codegen/tests/rejected_alternative.rs, the chain without muscles): ∂θ̈/∂y
/// takes 168 / 597 / 1540 nodes this way for 2 / 3 / 4 segments, against 181 / 774 /
/// 2587 for Cramer's rule differentiated symbolically (1.1x / 1.3x / 1.7x, growing with
/// the N! terms of the determinant).
#[derive(Debug, Clone)]
pub struct Ldlt {
    n: usize,
    /// Strictly lower part, row-major (entries above the diagonal unused).
    l: Vec<Id>,
    inv_d: Vec<Id>,
}

impl Ldlt {
    pub fn factor(a: &mut Arena, m: &[Id], n: usize) -> Ldlt {
        let zero = a.num(0.0);
        let mut l = vec![zero; n * n];
        let mut d = vec![zero; n];
        let mut inv_d = vec![zero; n];
        for j in 0..n {
            let mut dj = m[j * n + j];
            for k in 0..j {
                let t = a.powi(l[j * n + k], 2);
                let t = a.mul(t, d[k]);
                dj = a.sub(dj, t);
            }
            d[j] = dj;
            let one = a.num(1.0);
            inv_d[j] = a.div(one, dj);
            for i in j + 1..n {
                let mut s = m[i * n + j];
                for k in 0..j {
                    let t = a.mul(l[i * n + k], l[j * n + k]);
                    let t = a.mul(t, d[k]);
                    s = a.sub(s, t);
                }
                l[i * n + j] = a.mul(s, inv_d[j]);
            }
        }
        Ldlt { n, l, inv_d }
    }

    /// x = M⁻¹ b.
    pub fn solve(&self, a: &mut Arena, b: &[Id]) -> Vec<Id> {
        let n = self.n;
        let mut z = b.to_vec();
        for i in 0..n {
            for k in 0..i {
                let t = a.mul(self.l[i * n + k], z[k]);
                z[i] = a.sub(z[i], t);
            }
        }
        for (zi, &inv) in z.iter_mut().zip(&self.inv_d) {
            *zi = a.mul(*zi, inv);
        }
        for i in (0..n).rev() {
            for k in i + 1..n {
                let t = a.mul(self.l[k * n + i], z[k]);
                z[i] = a.sub(z[i], t);
            }
        }
        z
    }
}
