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
///
/// Slices passed to the methods always have length [`System::dim`]. A system of a size
/// known at compile time may convert them (`<&[f64; 12]>::try_from(y)`) to let the
/// compiler drop bounds checks; the integrator's stack path
/// ([`crate::Rosenbrock::integrate_sized`]) hands it slices of arrays of that size.
pub trait System {
    /// Number of state variables.
    fn dim(&self) -> usize;

    /// dy = f(t, y). `y.len() == dy.len() == self.dim()`.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]);

    /// jac = ∂f/∂y at (t, y), column-major `dim × dim`.
    ///
    /// `jac` arrives filled with zeros, so a sparse Jacobian need only write its nonzeros.
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]);

    /// dfdt = ∂f/∂t at (t, y). Rosenbrock methods need it for non-autonomous systems.
    /// `dfdt` arrives filled with zeros, so a sparse ∂f/∂t need only write its non-zeros.
    ///
    /// `fy` is f(t, y), which the integrator has already evaluated; the default uses it for
    /// a one-sided finite difference (one extra f evaluation, no allocation), adequate for
    /// the error-controlled methods. Systems that can do better override it and ignore
    /// `fy`; autonomous systems should override [`System::is_autonomous`] instead, and then
    /// this is never called.
    fn time_derivative(&self, t: f64, y: &[f64], fy: &[f64], dfdt: &mut [f64]) {
        if self.is_autonomous() {
            dfdt.fill(0.0);
            return;
        }
        // Step of √ε relative to t, rounded so that t + dt − t is exactly dt: the
        // difference quotient then has no error from representing t + dt.
        let step = f64::EPSILON.sqrt() * t.abs().max(1.0);
        let dt = (t + step) - t;
        self.rhs(t + dt, y, dfdt);
        for (d, f0) in dfdt.iter_mut().zip(fy) {
            *d = (*d - f0) / dt;
        }
    }

    /// J and, unless [`System::is_autonomous`], ∂f/∂t at one (t, y), as a step's start
    /// needs them: `jac` and `dfdt` as in [`System::jacobian`] and
    /// [`System::time_derivative`] (both arrive zeroed; `dfdt` is left alone for an
    /// autonomous system). A system whose two share work (generated code: the muscles'
    /// exps and force curves) overrides this to compute it once; the values must be those
    /// of the two calls, bit for bit.
    fn jacobian_and_time_derivative(
        &self,
        t: f64,
        y: &[f64],
        fy: &[f64],
        jac: &mut [f64],
        dfdt: &mut [f64],
    ) {
        self.jacobian(t, y, jac);
        if !self.is_autonomous() {
            self.time_derivative(t, y, fy, dfdt);
        }
    }

    /// True when f does not depend on t (then ∂f/∂t is never evaluated).
    fn is_autonomous(&self) -> bool {
        false
    }

    /// True when [`System::jacobian`] and [`System::time_derivative`] write the same
    /// entries at every call and leave the others alone (a fixed sparsity pattern, as
    /// generated code has): their storage is then zeroed once per solve rather than
    /// before every call. The default, false, zeroes every time.
    fn fixed_sparsity(&self) -> bool {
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
