//! Storage and the linear algebra of one step: the Jacobian, the LU factorisation of
//! `W = I/(hγ) − J` and back-substitutions with it.
//!
//! The stepping core is generic over [`Backend`], with two implementations:
//!
//! * [`Stack<N>`]: state size known at compile time; vectors are `[f64; N]`, matrices
//!   nalgebra `SMatrix<f64, N, N>`, the LU nalgebra's partial-pivoting LU on the stack.
//!   Nothing is allocated on the heap, per step or per solve.
//! * [`Heap`]: state size known at run time; vectors are `Vec<f64>` allocated once per
//!   solve, matrices nalgebra `DMatrix`. nalgebra's `LU::new` takes its matrix by value
//!   and builds a permutation sequence, so each factorisation makes two allocations (an
//!   `n × n` matrix and `n` pivot pairs), small beside the O(n³) factorisation.

use nalgebra::{Const, DMatrix, DVectorViewMut, DimMin, SMatrix, SVectorViewMut, LU};

/// Failure of a factorisation: `W` is singular or has non-finite entries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Singular;

/// Vectors, Jacobian and LU of one solve.
pub trait Backend {
    /// A state-sized vector.
    type Vector: AsRef<[f64]> + AsMut<[f64]> + Clone;

    /// Workspace for a system of dimension `n`. `Stack<N>` requires `n == N`.
    fn new(n: usize) -> Self;

    /// A zero vector.
    fn zeros(&self) -> Self::Vector;

    /// The Jacobian storage, column-major `n × n`.
    fn jacobian_mut(&mut self) -> &mut [f64];

    /// The Jacobian, column-major.
    fn jacobian(&self) -> &[f64];

    /// Factorises `W = shift·I − J` (shift = 1/(hγ), units 1/s).
    fn factor(&mut self, shift: f64) -> Result<(), Singular>;

    /// Overwrites `rhs` with `W⁻¹ rhs`, using the last successful factorisation.
    fn solve(&self, rhs: &mut [f64]);
}

/// A factorisation is usable when every pivot is finite and nonzero: nalgebra's LU skips
/// zero columns instead of failing, and NaNs from a bad Jacobian would pass silently.
fn pivots_ok(mut diag: impl Iterator<Item = f64>) -> bool {
    diag.all(|p| p.is_finite() && p != 0.0)
}

/// Stack storage for systems of compile-time size `N`.
///
/// nalgebra implements its fixed-size LU through typenum, for `N ≤ 127`; the bound
/// `Const<N>: DimMin<Const<N>, Output = Const<N>>` says so and holds for every concrete
/// size in that range, so callers never write it.
pub struct Stack<const N: usize>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    jac: SMatrix<f64, N, N>,
    lu: Option<LU<f64, Const<N>, Const<N>>>,
}

impl<const N: usize> Backend for Stack<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    type Vector = [f64; N];

    fn new(n: usize) -> Self {
        assert_eq!(n, N, "Stack<{N}> used for a system of dimension {n}");
        Stack {
            jac: SMatrix::zeros(),
            lu: None,
        }
    }

    fn zeros(&self) -> [f64; N] {
        [0.0; N]
    }

    fn jacobian_mut(&mut self) -> &mut [f64] {
        self.jac.as_mut_slice()
    }

    fn jacobian(&self) -> &[f64] {
        self.jac.as_slice()
    }

    fn factor(&mut self, shift: f64) -> Result<(), Singular> {
        let mut w = -self.jac;
        for i in 0..N {
            w[(i, i)] += shift;
        }
        let lu = LU::new(w);
        let ok = pivots_ok((0..N).map(|i| lu.lu_internal()[(i, i)]));
        self.lu = if ok { Some(lu) } else { None };
        if ok {
            Ok(())
        } else {
            Err(Singular)
        }
    }

    fn solve(&self, rhs: &mut [f64]) {
        let lu = self.lu.as_ref().expect("solve before a successful factor");
        let mut b = SVectorViewMut::<f64, N>::from_slice(rhs);
        // Cannot fail: the pivots were checked in `factor`.
        lu.solve_mut(&mut b);
    }
}

/// Heap storage for systems whose size is known at run time.
pub struct Heap {
    n: usize,
    jac: DMatrix<f64>,
    lu: Option<LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
}

impl Backend for Heap {
    type Vector = Vec<f64>;

    fn new(n: usize) -> Self {
        Heap {
            n,
            jac: DMatrix::zeros(n, n),
            lu: None,
        }
    }

    fn zeros(&self) -> Vec<f64> {
        vec![0.0; self.n]
    }

    fn jacobian_mut(&mut self) -> &mut [f64] {
        self.jac.as_mut_slice()
    }

    fn jacobian(&self) -> &[f64] {
        self.jac.as_slice()
    }

    fn factor(&mut self, shift: f64) -> Result<(), Singular> {
        // LU::new consumes its matrix and has no way to hand it back, hence the
        // allocation per factorisation (documented at the module top).
        let mut w = -&self.jac;
        for i in 0..self.n {
            w[(i, i)] += shift;
        }
        let lu = LU::new(w);
        let ok = pivots_ok((0..self.n).map(|i| lu.lu_internal()[(i, i)]));
        self.lu = if ok { Some(lu) } else { None };
        if ok {
            Ok(())
        } else {
            Err(Singular)
        }
    }

    fn solve(&self, rhs: &mut [f64]) {
        let lu = self.lu.as_ref().expect("solve before a successful factor");
        let n = rhs.len();
        let mut b = DVectorViewMut::from_slice(rhs, n);
        lu.solve_mut(&mut b);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// W⁻¹ applied to W x must return x, for both backends and a non-symmetric J that
    /// needs pivoting.
    fn check<B: Backend>(n: usize) {
        let mut b = B::new(n);
        let jac = b.jacobian_mut();
        for j in 0..n {
            for i in 0..n {
                // Large off-diagonal entries force row exchanges.
                jac[i + j * n] =
                    ((i * 7 + j * 3) % 11) as f64 - 5.0 + if i == j { 0.5 } else { 0.0 };
            }
        }
        let shift = 0.75;
        b.factor(shift).unwrap();
        let x: Vec<f64> = (0..n).map(|i| (i as f64 + 1.0).sin()).collect();
        // rhs = (shift I − J) x
        let jac = b.jacobian();
        let mut rhs: Vec<f64> = (0..n)
            .map(|i| shift * x[i] - (0..n).map(|j| jac[i + j * n] * x[j]).sum::<f64>())
            .collect();
        b.solve(&mut rhs);
        for i in 0..n {
            assert!((rhs[i] - x[i]).abs() < 1e-11, "{i}: {} vs {}", rhs[i], x[i]);
        }
    }

    #[test]
    fn stack_lu_solves() {
        check::<Stack<5>>(5);
        check::<Stack<12>>(12);
    }

    #[test]
    fn heap_lu_solves() {
        check::<Heap>(5);
        check::<Heap>(40);
    }

    #[test]
    fn singular_and_non_finite_are_reported() {
        let mut b = Stack::<2>::new(2);
        // J = shift·I exactly: W = 0.
        b.jacobian_mut().copy_from_slice(&[2.0, 0.0, 0.0, 2.0]);
        assert_eq!(b.factor(2.0), Err(Singular));
        b.jacobian_mut().copy_from_slice(&[f64::NAN, 0.0, 0.0, 1.0]);
        assert_eq!(b.factor(2.0), Err(Singular));
        let mut h = Heap::new(2);
        h.jacobian_mut().copy_from_slice(&[2.0, 0.0, 0.0, 2.0]);
        assert_eq!(h.factor(2.0), Err(Singular));
    }
}
