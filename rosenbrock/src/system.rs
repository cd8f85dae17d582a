//! What an integrator needs to know about an ODE system y' = f(t, y), and nothing more.
//!
//! The generated arm model, the hand-written reference and the literature test problems
//! (Robertson, van der Pol, HIRES, ...) all implement [`System`]. The integrator never
//! learns what the state means.

/// A first-order ODE system y' = f(t, y) of fixed dimension, with an exact Jacobian.
///
/// Matrices are dense and **column-major**: `jac[i + j * dim]` = ∂f_i/∂y_j, the layout of
/// nalgebra and faer, so a slice can be wrapped without copying.
///
/// Non-smooth times: a system whose right-hand side is smooth only piecewise in t (the
/// arm's muscles switch on and off) lists the times where it is not smooth with
/// [`System::breakpoints`]. The integrator steps exactly onto each breakpoint, calls
/// [`System::enter_piece`] there (which may switch the system's regime and change the
/// state, e.g. reset a muscle's contractile state), and restarts its step control, so no
/// step ever straddles a breakpoint and no stage sees another piece's regime.
pub trait System {
    /// Number of state variables.
    fn dim(&self) -> usize;

    /// dy = f(t, y). `y.len() == dy.len() == self.dim()`.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]);

    /// jac = ∂f/∂y at (t, y), column-major `dim × dim`.
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]);

    /// dfdt = ∂f/∂t at (t, y). Rosenbrock methods need it for non-autonomous systems.
    ///
    /// The default is a one-sided finite difference (one extra f evaluation), adequate
    /// for the error-controlled methods; systems that can do better override it, and
    /// autonomous systems should return zeros by overriding [`System::is_autonomous`].
    fn time_derivative(&self, t: f64, y: &[f64], dfdt: &mut [f64]) {
        let n = y.len();
        if self.is_autonomous() {
            dfdt.fill(0.0);
            return;
        }
        let h = f64::EPSILON.sqrt() * t.abs().max(1.0);
        let mut f1 = vec![0.0; n];
        self.rhs(t, y, dfdt);
        self.rhs(t + h, y, &mut f1);
        for i in 0..n {
            dfdt[i] = (f1[i] - dfdt[i]) / h;
        }
    }

    /// True when f does not depend on t (then ∂f/∂t is never evaluated).
    fn is_autonomous(&self) -> bool {
        false
    }

    /// Times (s, ascending) at which f is not smooth. The integrator steps onto every one
    /// that lies inside the integration interval.
    fn breakpoints(&self) -> &[f64] {
        &[]
    }

    /// Called at the start of integration (with t = t0) and again on arrival at every
    /// breakpoint, before any f evaluation in the piece that starts at `t`. The system
    /// may switch regime and modify the state in place.
    fn enter_piece(&mut self, _t: f64, _y: &mut [f64]) {}
}
