//! Storage and the linear algebra of one step: the Jacobian, the LU factorisation of
//! `W = I/(hγ) − J` and back-substitutions with it.
//!
//! The stepping core is generic over [`Backend`], with these implementations:
//!
//! * [`Stack<N>`]: state size known at compile time; vectors are `[f64; N]`, matrices
//!   nalgebra `SMatrix<f64, N, N>`, the LU nalgebra's partial-pivoting LU on the stack.
//!   Nothing is allocated on the heap, per step or per solve.
//! * [`Heap`]: state size known at run time; vectors are `Vec<f64>` allocated once per
//!   solve, matrices nalgebra `DMatrix`. nalgebra's `LU::new` takes its matrix by value
//!   and builds a permutation sequence, so each factorisation makes two allocations (an
//!   `n × n` matrix and `n` pivot pairs), small beside the O(n³) factorisation.
//! * `Faer` (feature `faer`, off by default): run-time size, faer's partial-pivoting LU
//!   in place, for comparison.
//!
//! Measured (PERFORMANCE.md, Brusselator, Rodas5P, rtol 1e-6, per solve, heap / stack /
//! faer): 50 / 42 / 69 µs at 12 states, 463 / 478 / 472 µs at 50, 2.65 / 2.82 / 1.48 ms
//! at 100: the stack path is fastest at the arm's size, faer only from about 100 states.

use lanes::{Bool, Real};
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

/// The partial-pivoting LU of `shift·I − jac` on the stack, if its pivots are usable.
fn stack_lu<const N: usize>(
    jac: &SMatrix<f64, N, N>,
    shift: f64,
) -> Option<LU<f64, Const<N>, Const<N>>>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    let mut w = -jac;
    for i in 0..N {
        w[(i, i)] += shift;
    }
    let lu = LU::new(w);
    pivots_ok((0..N).map(|i| lu.lu_internal()[(i, i)])).then_some(lu)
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
        self.lu = stack_lu(&self.jac, shift);
        self.lu.as_ref().map(|_| ()).ok_or(Singular)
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

/// Dense storage with faer's partial-pivoting LU, for the comparison with the nalgebra
/// backends (feature `faer`, off by default; see PERFORMANCE.md).
///
/// The Jacobian is a contiguous column-major `Vec<f64>` (a `faer::Mat` pads its
/// columns, so it cannot hand out the `n × n` slice [`Backend::jacobian_mut`] promises);
/// `W` and its LU live in a `faer::Mat<f64>` allocated once, factorised in place by
/// `faer::linalg::lu::partial_pivoting::factor::lu_in_place` with preallocated
/// permutations and scratch, so nothing is allocated per step. faer's high-level
/// `Mat::partial_piv_lu` would copy the matrix, split L and U and allocate its scratch on
/// every call. Sequential (`Par::Seq`): the sizes here are far below faer's parallel
/// threshold.
#[cfg(feature = "faer")]
pub struct Faer {
    n: usize,
    jac: Vec<f64>,
    lu: faer::Mat<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    /// Scratch of the factorisation and of the row permutation in `solve` (which takes
    /// `&self`, hence the cell).
    scratch: core::cell::RefCell<faer::dyn_stack::MemBuffer>,
    factored: bool,
}

#[cfg(feature = "faer")]
impl Backend for Faer {
    type Vector = Vec<f64>;

    fn new(n: usize) -> Self {
        use faer::linalg::lu::partial_pivoting::{factor, solve};
        let par = faer::Par::Seq;
        let req = factor::lu_in_place_scratch::<usize, f64>(n, n, par, Default::default())
            .or(solve::solve_in_place_scratch::<usize, f64>(n, 1, par));
        Faer {
            n,
            jac: vec![0.0; n * n],
            lu: faer::Mat::zeros(n, n),
            perm: vec![0; n],
            perm_inv: vec![0; n],
            scratch: core::cell::RefCell::new(faer::dyn_stack::MemBuffer::new(req)),
            factored: false,
        }
    }

    fn zeros(&self) -> Vec<f64> {
        vec![0.0; self.n]
    }

    fn jacobian_mut(&mut self) -> &mut [f64] {
        &mut self.jac
    }

    fn jacobian(&self) -> &[f64] {
        &self.jac
    }

    fn factor(&mut self, shift: f64) -> Result<(), Singular> {
        use faer::linalg::lu::partial_pivoting::factor;
        let n = self.n;
        self.factored = false;
        for j in 0..n {
            for i in 0..n {
                self.lu[(i, j)] = -self.jac[i + j * n];
            }
            self.lu[(j, j)] += shift;
        }
        let mut buf = self.scratch.borrow_mut();
        factor::lu_in_place(
            self.lu.as_mut(),
            &mut self.perm,
            &mut self.perm_inv,
            faer::Par::Seq,
            faer::dyn_stack::MemStack::new(&mut buf),
            Default::default(),
        );
        drop(buf);
        // faer's LU, like nalgebra's, divides by a zero pivot without failing.
        if pivots_ok((0..n).map(|i| self.lu[(i, i)])) {
            self.factored = true;
            Ok(())
        } else {
            Err(Singular)
        }
    }

    fn solve(&self, rhs: &mut [f64]) {
        use faer::linalg::lu::partial_pivoting::solve;
        assert!(self.factored, "solve before a successful factor");
        let n = self.n;
        // Cannot fail: `perm` and `perm_inv` are the inverse pair `lu_in_place` wrote.
        let perm = faer::perm::PermRef::new_checked(&self.perm, &self.perm_inv, n);
        let mut buf = self.scratch.borrow_mut();
        solve::solve_in_place(
            self.lu.as_ref(),
            self.lu.as_ref(),
            perm,
            faer::MatMut::from_column_major_slice_mut(rhs, n, 1),
            faer::Par::Seq,
            faer::dyn_stack::MemStack::new(&mut buf),
        );
    }
}

/// The partial-pivoting LU of a `Q × Q` Schur complement (unit lower triangle below the
/// diagonal) and its row permutation; `None` when a pivot is zero or not finite.
#[allow(clippy::type_complexity)]
fn complement_lu<const Q: usize>(mut s: [[f64; Q]; Q]) -> Option<([[f64; Q]; Q], [usize; Q])> {
    let mut perm = [0usize; Q];
    for (i, p) in perm.iter_mut().enumerate() {
        *p = i;
    }
    for col in 0..Q {
        let piv = (col..Q)
            .max_by(|&a, &b| s[a][col].abs().total_cmp(&s[b][col].abs()))
            .unwrap_or(col);
        s.swap(col, piv);
        perm.swap(col, piv);
        let p = s[col][col];
        if !(p.is_finite() && p != 0.0) {
            return None;
        }
        for r in col + 1..Q {
            let f = s[r][col] / p;
            s[r][col] = f;
            for c in col + 1..Q {
                s[r][c] -= f * s[col][c];
            }
        }
    }
    Some((s, perm))
}

/// Storage and a structured solve for second-order systems with internal states:
/// y = (q, v, z) with `Q` positions q, `Q` velocities v and `N − 2Q` internal states z,
/// where q' = v exactly and each z_k' depends on z only through z_k (∂z'/∂z diagonal).
/// The arm is such a system (joint angles, joint velocities, one CC angle per muscle).
///
/// W = shift·I − J is then solved through its Schur complement on the velocity block:
/// a `Q × Q` LU instead of an `N × N` one. With h' = 1/shift and D = shift − diag(J_zz),
///
/// ```text
/// S = shift·I − J_vv − J_vq·h' − J_vz D⁻¹ (J_zq·h' + J_zv)
/// ```
///
/// For the 12-state arm (Q = 3) this is about 100 flops per factorisation against ~600
/// for the dense LU, and the solves shrink likewise. Every factorisation first checks
/// the structure (the q rows of J are exactly (0, I, 0), J_zz is diagonal) and falls
/// back to a dense partial-pivoting LU when it does not hold, so a system that breaks
/// the assumption is solved correctly, only slower. Pivoting is partial within the
/// `Q × Q` complement; D is not pivoted, so a D entry of zero (or non-finite) is
/// reported as [`Singular`] and the step is retried with a smaller h. The position
/// rows are eliminated with `shift` as pivot against unit entries, which is backward
/// stable for shift ≥ 1 (steps with hγ below one time unit); longer steps use the dense
/// LU.
///
/// Written once over the number type `R` ([`lanes::Real`]): `R = f64` is the [`Backend`]
/// of one solve; `R = lanes::F64s<L>` factorises and solves `L` lanes' matrices at once
/// (each lane with its own shift) for the lane driver, with the structure check, the
/// dense fallback and the `Q × Q` pivoting done per lane and everything else lane-wide,
/// in the order of the `f64` code.
pub struct MechanicalBlocks<const N: usize, const Q: usize, R: Real = f64>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    /// Column-major: `jac[j][i]` = ∂f_i/∂y_j.
    jac: [[R; N]; N],
    shift: R,
    /// 1/shift.
    hp: R,
    /// D⁻¹ per internal state.
    d_inv: [R; N],
    /// G = J_zq·h' + J_zv, row-major (N − 2Q) × Q, stored N × Q.
    g: [[R; Q]; N],
    /// LU of S (row-major, unit lower below the diagonal) and its row permutation
    /// (`perm[i]` holds, per lane, the index of the row that moved to row i).
    s_lu: [[R; Q]; Q],
    perm: [R; Q],
    /// Lanes solved by the dense LU (structure broken or shift < 1), and their LUs.
    dense: R::Bool,
    dense_lu: R::PerLane<Option<LU<f64, Const<N>, Const<N>>>>,
    /// Some lane of the last factorisation uses the structured solve.
    any_structured: bool,
    /// Lane factorisations that used the dense LU so far.
    pub(crate) dense_factorizations: usize,
}

impl<const N: usize, const Q: usize, R: Real> MechanicalBlocks<N, Q, R>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    /// Storage for `N` states of which `Q` are positions.
    ///
    /// # Panics
    /// If `2Q > N`.
    pub fn with_sizes() -> Self {
        assert!(2 * Q <= N, "MechanicalBlocks<{N}, {Q}>: 2Q exceeds N");
        let zero = R::splat(0.0);
        MechanicalBlocks {
            jac: [[zero; N]; N],
            shift: R::splat(1.0),
            hp: R::splat(1.0),
            d_inv: [zero; N],
            g: [[zero; Q]; N],
            s_lu: [[zero; Q]; Q],
            perm: std::array::from_fn(|i| R::splat(i as f64)),
            dense: Bool::splat(false),
            dense_lu: R::per_lane(|_| None),
            any_structured: false,
            dense_factorizations: 0,
        }
    }

    /// The Jacobian, column-major: `jacobian_lanes()[j][i]` = ∂f_i/∂y_j.
    #[inline(always)]
    pub fn jacobian_lanes(&self) -> &[[R; N]; N] {
        &self.jac
    }

    /// The Jacobian's storage, for the system to write.
    #[inline(always)]
    pub fn jacobian_lanes_mut(&mut self) -> &mut [[R; N]; N] {
        &mut self.jac
    }

    /// Factorises `shift·I − J` in the lanes of `part`; returns the lanes whose matrix is
    /// singular (or not finite). Other lanes are left unfactorised.
    #[inline(always)]
    pub fn factor_lanes(&mut self, shift: R, part: R::Bool) -> R::Bool {
        let jac = &self.jac;
        self.shift = shift;
        // The structure: position rows exactly (0, I, 0), the internal block diagonal.
        let mut broken: R::Bool = Bool::splat(false);
        for i in 0..Q {
            for (j, col) in jac.iter().enumerate() {
                let want = if j == Q + i { 1.0 } else { 0.0 };
                broken = broken | !col[i].eq_lanes(R::splat(want));
            }
        }
        for j in 2 * Q..N {
            for i in 2 * Q..N {
                if i != j {
                    broken = broken | !jac[j][i].eq_lanes(R::splat(0.0));
                }
            }
        }
        let dense = shift.lt(R::splat(1.0)) | broken;
        self.dense = dense;
        let mut singular = R::per_lane(|_| false);
        self.any_structured = false;
        for l in 0..R::LANES {
            if !part.lane(l) {
                continue;
            }
            if dense.lane(l) {
                self.dense_factorizations += 1;
                let m = SMatrix::<f64, N, N>::from_fn(|i, j| jac[j][i].lane(l));
                let lu = stack_lu(&m, shift.lane(l));
                singular.as_mut()[l] = lu.is_none();
                self.dense_lu.as_mut()[l] = lu;
            } else {
                self.dense_lu.as_mut()[l] = None;
                self.any_structured = true;
            }
        }
        if !self.any_structured {
            return Bool::from_fn(|l| singular.as_ref()[l]);
        }
        let hp = R::splat(1.0) / shift;
        self.hp = hp;
        let mut d_bad: R::Bool = Bool::splat(false);
        for k in 2 * Q..N {
            let d = shift - jac[k][k];
            d_bad = d_bad | !(d.is_finite() & !d.eq_lanes(R::splat(0.0)));
            self.d_inv[k] = R::splat(1.0) / d;
            for c in 0..Q {
                self.g[k][c] = jac[c][k] * hp + jac[Q + c][k];
            }
        }
        let mut s = [[R::splat(0.0); Q]; Q];
        for r in 0..Q {
            for c in 0..Q {
                let mut x = -jac[Q + c][Q + r] - jac[c][Q + r] * hp;
                for k in 2 * Q..N {
                    x -= jac[k][Q + r] * self.d_inv[k] * self.g[k][c];
                }
                if r == c {
                    x += shift;
                }
                s[r][c] = x;
            }
        }
        // The Q × Q partial-pivoting LU, lane by lane (pivoting is a decision per lane).
        for l in 0..R::LANES {
            if !part.lane(l) || dense.lane(l) {
                continue;
            }
            if d_bad.lane(l) {
                singular.as_mut()[l] = true;
                continue;
            }
            let sl: [[f64; Q]; Q] =
                std::array::from_fn(|r| std::array::from_fn(|c| s[r][c].lane(l)));
            match complement_lu(sl) {
                Some((lu, perm)) => {
                    for r in 0..Q {
                        for c in 0..Q {
                            self.s_lu[r][c].set_lane(l, lu[r][c]);
                        }
                    }
                    for (i, &p) in perm.iter().enumerate() {
                        self.perm[i].set_lane(l, p as f64);
                    }
                }
                None => singular.as_mut()[l] = true,
            }
        }
        Bool::from_fn(|l| singular.as_ref()[l])
    }

    /// Overwrites `rhs` with `W⁻¹ rhs` in the lanes of `ok`, with the last
    /// factorisation (other lanes get garbage).
    #[inline(always)]
    pub fn solve_lanes(&self, rhs: &mut [R; N], ok: R::Bool) {
        let mut saved = R::per_lane(|_| [0.0; N]);
        let dense_ok = ok & self.dense;
        let any_dense = dense_ok.any();
        if any_dense {
            for l in 0..R::LANES {
                if dense_ok.lane(l) {
                    saved.as_mut()[l] = std::array::from_fn(|k| rhs[k].lane(l));
                }
            }
        }
        if self.any_structured {
            self.solve_structured(rhs);
        }
        if any_dense {
            for l in 0..R::LANES {
                if !dense_ok.lane(l) {
                    continue;
                }
                let lu = self.dense_lu.as_ref()[l]
                    .as_ref()
                    .expect("dense lane factorised");
                let x = &mut saved.as_mut()[l];
                lu.solve_mut(&mut SVectorViewMut::<f64, N>::from_slice(x));
                for k in 0..N {
                    rhs[k].set_lane(l, x[k]);
                }
            }
        }
    }

    /// The structured solve in every lane.
    #[inline(always)]
    fn solve_structured(&self, rhs: &mut [R; N]) {
        let hp = self.hp;
        let jac = &self.jac;
        // r1' = r1/shift; q = D⁻¹ (r3 + J_zq r1')
        let r1: [R; Q] = std::array::from_fn(|i| rhs[i] * hp);
        let mut q = [R::splat(0.0); N];
        for k in 2 * Q..N {
            let mut x = rhs[k];
            for c in 0..Q {
                x += jac[c][k] * r1[c];
            }
            q[k] = x * self.d_inv[k];
        }
        // S b = r2 + J_vq r1' + J_vz q
        let mut b = [R::splat(0.0); Q];
        for r in 0..Q {
            let mut x = rhs[Q + r];
            for c in 0..Q {
                x += jac[c][Q + r] * r1[c];
            }
            for k in 2 * Q..N {
                x += jac[k][Q + r] * q[k];
            }
            b[r] = x;
        }
        // x[i] = b[perm[i]], per lane.
        let mut x: [R; Q] = std::array::from_fn(|i| {
            let mut xi = b[Q - 1];
            for (r, &br) in b.iter().enumerate().take(Q - 1) {
                xi = R::select(self.perm[i].eq_lanes(R::splat(r as f64)), br, xi);
            }
            xi
        });
        for i in 0..Q {
            for c in 0..i {
                let xc = x[c];
                x[i] -= self.s_lu[i][c] * xc;
            }
        }
        for i in (0..Q).rev() {
            for c in i + 1..Q {
                let xc = x[c];
                x[i] -= self.s_lu[i][c] * xc;
            }
            x[i] /= self.s_lu[i][i];
        }
        // a = r1' + b/shift; z = q + D⁻¹ G b
        for i in 0..Q {
            rhs[i] = r1[i] + x[i] * hp;
            rhs[Q + i] = x[i];
        }
        for k in 2 * Q..N {
            let mut gb = R::splat(0.0);
            for c in 0..Q {
                gb += self.g[k][c] * x[c];
            }
            rhs[k] = q[k] + self.d_inv[k] * gb;
        }
    }
}

impl<const N: usize, const Q: usize> Backend for MechanicalBlocks<N, Q, f64>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    type Vector = [f64; N];

    fn new(n: usize) -> Self {
        assert_eq!(
            n, N,
            "MechanicalBlocks<{N}, {Q}> used for a system of dimension {n}"
        );
        Self::with_sizes()
    }

    fn zeros(&self) -> [f64; N] {
        [0.0; N]
    }

    fn jacobian_mut(&mut self) -> &mut [f64] {
        self.jac.as_flattened_mut()
    }

    fn jacobian(&self) -> &[f64] {
        self.jac.as_flattened()
    }

    fn factor(&mut self, shift: f64) -> Result<(), Singular> {
        if self.factor_lanes(shift, true) {
            Err(Singular)
        } else {
            Ok(())
        }
    }

    fn solve(&self, rhs: &mut [f64]) {
        let rhs: &mut [f64; N] = rhs.try_into().expect("a vector of the system's size");
        self.solve_lanes(rhs, true);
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

    /// A Jacobian with the mechanical structure: (0, I, 0) position rows, diagonal
    /// internal block, everything else dense.
    fn mechanical_jacobian(jac: &mut [f64], n: usize, q: usize, seed: usize) {
        for j in 0..n {
            for i in 0..n {
                jac[i + j * n] = if i < q {
                    if j == q + i {
                        1.0
                    } else {
                        0.0
                    }
                } else if i >= 2 * q && j >= 2 * q && i != j {
                    0.0
                } else {
                    (((i * 7 + j * 3 + seed) % 11) as f64 - 5.0) * if i == j { 40.0 } else { 1.0 }
                };
            }
        }
    }

    fn check_mechanical<const N: usize, const Q: usize>(structured: bool)
    where
        Const<N>: DimMin<Const<N>, Output = Const<N>>,
    {
        for seed in 0..5 {
            for shift in [1e-3, 0.75, 30.0, 1e5] {
                let mut b = MechanicalBlocks::<N, Q>::new(N);
                mechanical_jacobian(b.jacobian_mut(), N, Q, seed);
                if !structured {
                    b.jacobian_mut()[0] = 0.5; // breaks q' = v: the dense fallback solves
                }
                b.factor(shift).unwrap();
                assert_eq!(!b.dense, structured && shift >= 1.0);
                let x: Vec<f64> = (0..N).map(|i| (i as f64 + 1.0).sin()).collect();
                let jac = b.jacobian();
                let mut rhs: Vec<f64> = (0..N)
                    .map(|i| shift * x[i] - (0..N).map(|j| jac[i + j * N] * x[j]).sum::<f64>())
                    .collect();
                let r0 = rhs.clone();
                b.solve(&mut rhs);
                // Backward error: the residual of the computed solution against the
                // size of W and of the solution (forward error also carries cond(W),
                // which is large for shift → 0).
                let w = |i: usize, j: usize| if i == j { shift } else { 0.0 } - jac[i + j * N];
                let w_norm = (0..N)
                    .map(|i| (0..N).map(|j| w(i, j).abs()).sum::<f64>())
                    .fold(0.0, f64::max);
                let x_norm = rhs.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for i in 0..N {
                    let res = (0..N).map(|j| w(i, j) * rhs[j]).sum::<f64>() - r0[i];
                    assert!(
                        res.abs() <= 1e-13 * w_norm * x_norm,
                        "shift {shift} seed {seed} row {i}: residual {res:e}"
                    );
                }
                // And where W is well conditioned, the solution itself.
                if shift >= 0.75 {
                    for i in 0..N {
                        assert!(
                            (rhs[i] - x[i]).abs() < 1e-10,
                            "shift {shift} seed {seed} row {i}: {} vs {}",
                            rhs[i],
                            x[i]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn mechanical_blocks_solve_like_the_dense_lu() {
        check_mechanical::<12, 3>(true);
        check_mechanical::<16, 4>(true);
        check_mechanical::<4, 2>(true);
        check_mechanical::<12, 3>(false);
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

    #[cfg(feature = "faer")]
    #[test]
    fn faer_lu_solves() {
        check::<Faer>(5);
        check::<Faer>(40);
        let mut f = Faer::new(2);
        f.jacobian_mut().copy_from_slice(&[2.0, 0.0, 0.0, 2.0]);
        assert_eq!(f.factor(2.0), Err(Singular));
        f.jacobian_mut().copy_from_slice(&[f64::NAN, 0.0, 0.0, 1.0]);
        assert_eq!(f.factor(2.0), Err(Singular));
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
