//! Test problems with exact or published reference solutions.
//!
//! Each constructor returns a [`Problem`]: the system, the interval, the initial value
//! and the solution at the final time. Systems with a closed-form solution also have an
//! `exact(t)` method. Times are in the problems' own (dimensionless) units.

// Published values are copied with all their printed digits, even where f64 keeps
// fewer.
#![allow(clippy::excessive_precision)]

use lanes::{Dual, Real, Scalar};

use crate::sensitivity::Sensitivities;
use crate::system::System;

/// A system with its initial value and its solution at `t_end`.
#[derive(Clone, Debug)]
pub struct Problem<S> {
    /// Short name for reports.
    pub name: &'static str,
    /// The system.
    pub system: S,
    /// Start time.
    pub t0: f64,
    /// Final time.
    pub t_end: f64,
    /// y(t0).
    pub y0: Vec<f64>,
    /// y(t_end), exact or from the cited reference computation.
    pub y_end: Vec<f64>,
    /// Relative accuracy of `y_end` itself (about 1e-16 when exact).
    pub y_end_accuracy: f64,
}

// ---------------------------------------------------------------------------------------

/// y' = A y with `A = V diag(λ) V⁻¹`, `λ = (−1, −1000, −10⁴)` and
/// `V = [[1,0,0],[1,1,0],[1,1,1]]`, `V⁻¹ = [[1,0,0],[−1,1,0],[0,−1,1]]`: a dense,
/// non-normal, stiff linear system (stiffness ratio 10⁴) with `y(t) = V e^{Λt} V⁻¹ y₀`.
#[derive(Clone, Debug)]
pub struct LinearStiff {
    /// The matrix A, row-major.
    pub a: [[f64; 3]; 3],
    /// Eigenvalues λ.
    pub lambda: [f64; 3],
}

const V: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]];
const V_INV: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]];

/// `A = V diag(λ) V⁻¹`, over any number type (the value and, over dual numbers, its
/// derivatives with respect to λ).
fn linear_stiff_matrix<R: Real>(lambda: [R; 3]) -> [[R; 3]; 3] {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let mut x = R::splat(0.0);
            for k in 0..3 {
                x += lambda[k] * V[i][k] * V_INV[k][j];
            }
            x
        })
    })
}

impl LinearStiff {
    /// The system with eigenvalues `lambda` (and the same eigenvectors).
    pub fn new(lambda: [f64; 3]) -> Self {
        LinearStiff {
            a: linear_stiff_matrix(lambda),
            lambda,
        }
    }

    /// The exact sensitivities `∂y_i/∂λ_k` (as `[i][k]`) from `y0` at time `t`:
    /// `V diag(t e^{λ_k t}) V⁻¹ y₀`, column k.
    pub fn exact_sensitivity(&self, y0: &[f64], t: f64) -> [[f64; 3]; 3] {
        let w: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| V_INV[i][j] * y0[j]).sum::<f64>())
            .collect();
        std::array::from_fn(|i| {
            std::array::from_fn(|k| V[i][k] * t * (self.lambda[k] * t).exp() * w[k])
        })
    }

    /// The exact solution from `y0` at time `t`.
    pub fn exact(&self, y0: &[f64], t: f64) -> Vec<f64> {
        let w: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| V_INV[i][j] * y0[j]).sum::<f64>() * (self.lambda[i] * t).exp())
            .collect();
        (0..3)
            .map(|i| (0..3).map(|j| V[i][j] * w[j]).sum())
            .collect()
    }
}

impl System for LinearStiff {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        for i in 0..3 {
            let mut x = 0.0;
            for j in 0..3 {
                x += self.a[i][j] * y[j];
            }
            dy[i] = x;
        }
    }
    fn jacobian(&self, _t: f64, _y: &[f64], jac: &mut [f64]) {
        for i in 0..3 {
            for j in 0..3 {
                jac[i + 3 * j] = self.a[i][j];
            }
        }
    }
    fn is_autonomous(&self) -> bool {
        true
    }
}

/// Sensitivities with respect to the three eigenvalues λ.
impl Sensitivities<3, 3> for LinearStiff {
    fn rhs_dual(&self, _t: f64, y: &[Dual<3>; 3], dy: &mut [Dual<3>; 3]) {
        let a = linear_stiff_matrix(std::array::from_fn(|k| Dual::variable(self.lambda[k], k)));
        for i in 0..3 {
            let mut x = Dual::splat(0.0);
            for j in 0..3 {
                x += a[i][j] * y[j];
            }
            dy[i] = x;
        }
    }
    fn jacobian_dual(&self, _t: f64, _y: &[Dual<3>; 3], jac: &mut [[Dual<3>; 3]; 3]) {
        let a = linear_stiff_matrix(std::array::from_fn(|k| Dual::variable(self.lambda[k], k)));
        for i in 0..3 {
            for j in 0..3 {
                jac[j][i] = a[i][j];
            }
        }
    }
}

/// [`LinearStiff`] on [0, 2] from y₀ = (1, 2, 3).
pub fn linear_stiff() -> Problem<LinearStiff> {
    let lambda = [-1.0, -1000.0, -1e4];
    let system = LinearStiff::new(lambda);
    let y0 = vec![1.0, 2.0, 3.0];
    let y_end = system.exact(&y0, 2.0);
    Problem {
        name: "linear stiff",
        system,
        t0: 0.0,
        t_end: 2.0,
        y0,
        y_end,
        y_end_accuracy: 1e-15,
    }
}

// ---------------------------------------------------------------------------------------

/// A non-autonomous system with exact solution, nonlinear in y and explicit in t:
///
/// ```text
/// y₁' = −2 t y₁²                        y₁ = 1/(1 + t²)
/// y₂' = λ (y₂ − sin t) + cos t           y₂ = sin t       (Prothero & Robinson)
/// ```
///
/// Smooth and non-stiff for λ ≈ −1 (convergence-order tests); stiff for λ ≪ −1, where
/// methods without stiff accuracy suffer order reduction in y₂.
#[derive(Clone, Debug)]
pub struct NonAutonomous {
    /// λ of the Prothero–Robinson component.
    pub lambda: f64,
}

impl NonAutonomous {
    /// The exact solution through y(0) = (1, 0).
    pub fn exact(&self, t: f64) -> Vec<f64> {
        vec![1.0 / (1.0 + t * t), t.sin()]
    }
}

impl System for NonAutonomous {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = -2.0 * t * y[0] * y[0];
        dy[1] = self.lambda * (y[1] - t.sin()) + t.cos();
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) {
        jac[0] = -4.0 * t * y[0];
        jac[3] = self.lambda;
    }
    fn time_derivative(&self, t: f64, y: &[f64], _fy: &[f64], dfdt: &mut [f64]) {
        dfdt[0] = -2.0 * y[0] * y[0];
        dfdt[1] = -self.lambda * t.cos() - t.sin();
    }
}

/// [`NonAutonomous`] on [0, 3] from y(0) = (1, 0).
pub fn nonautonomous(lambda: f64) -> Problem<NonAutonomous> {
    let system = NonAutonomous { lambda };
    let y_end = system.exact(3.0);
    Problem {
        name: "non-autonomous",
        system,
        t0: 0.0,
        t_end: 3.0,
        y0: vec![1.0, 0.0],
        y_end,
        y_end_accuracy: 1e-16,
    }
}

// ---------------------------------------------------------------------------------------

/// Robertson's chemical kinetics (HW II, IV.1, eq. (1.4)):
///
/// ```text
/// y₁' = −0.04 y₁ + 10⁴ y₂ y₃
/// y₂' =  0.04 y₁ − 10⁴ y₂ y₃ − 3·10⁷ y₂²
/// y₃' =  3·10⁷ y₂²
/// ```
#[derive(Clone, Debug)]
pub struct Robertson {
    /// The rate constants (0.04, 10⁴, 3·10⁷), the parameters of its sensitivities.
    pub k: [f64; 3],
}

impl Robertson {
    /// The rate constants of the test problem.
    pub const RATES: [f64; 3] = [0.04, 1e4, 3e7];
}

/// Robertson's f with rate constants `k`, over any number type.
fn robertson_rhs<R: Real>(k: [R; 3], y: &[R], dy: &mut [R]) {
    let r1 = k[0] * y[0];
    let r2 = k[1] * y[1] * y[2];
    let r3 = k[2] * y[1] * y[1];
    dy[0] = -r1 + r2;
    dy[1] = r1 - r2 - r3;
    dy[2] = r3;
}

/// Robertson's ∂f/∂y (column-major, `jac[i + 3 j]`) through `put(i, j, value)`.
fn robertson_jacobian<R: Real>(k: [R; 3], y: &[R], mut put: impl FnMut(usize, usize, R))
where
    f64: Scalar<R>,
{
    put(0, 0, -k[0]);
    put(1, 0, k[0]);
    put(0, 1, k[1] * y[2]);
    put(1, 1, -(k[1] * y[2]) - k[2] * 2.0 * y[1]);
    put(2, 1, k[2] * 2.0 * y[1]);
    put(0, 2, k[1] * y[1]);
    put(1, 2, -(k[1] * y[1]));
}

impl System for Robertson {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        robertson_rhs(self.k, y, dy);
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) {
        robertson_jacobian(self.k, y, |i, j, x| jac[i + 3 * j] = x);
    }
    fn is_autonomous(&self) -> bool {
        true
    }
}

/// Sensitivities with respect to the three rate constants.
impl Sensitivities<3, 3> for Robertson {
    fn rhs_dual(&self, _t: f64, y: &[Dual<3>; 3], dy: &mut [Dual<3>; 3]) {
        robertson_rhs(std::array::from_fn(|p| Dual::variable(self.k[p], p)), y, dy);
    }
    fn jacobian_dual(&self, _t: f64, y: &[Dual<3>; 3], jac: &mut [[Dual<3>; 3]; 3]) {
        let k = std::array::from_fn(|p| Dual::variable(self.k[p], p));
        robertson_jacobian(k, y, |i, j, x| jac[j][i] = x);
    }
}

/// Robertson on [0, 40]. Reference y(40) = (0.7158270687194, 9.185534764558e−6,
/// 0.2841637457458): the value quoted in HW II, IV.1 to 10 digits, here to the 13 digits
/// in which independent Radau5 and BDF runs at tolerance 1e−12 agree.
pub fn robertson() -> Problem<Robertson> {
    Problem {
        name: "Robertson t=40",
        system: Robertson {
            k: Robertson::RATES,
        },
        t0: 0.0,
        t_end: 40.0,
        y0: vec![1.0, 0.0, 0.0],
        y_end: vec![0.7158270687194, 9.185534764558e-6, 0.2841637457458],
        y_end_accuracy: 1e-12,
    }
}

/// Robertson on [0, 10¹¹], the test set's `rober`: F. Mazzia & F. Iavernaro, *Test Set for
/// IVP Solvers* (Bari, release 2.4), reference computed with RADAU5 at tolerance 1e−14.
pub fn robertson_long() -> Problem<Robertson> {
    Problem {
        name: "Robertson t=1e11",
        system: Robertson {
            k: Robertson::RATES,
        },
        t0: 0.0,
        t_end: 1e11,
        y0: vec![1.0, 0.0, 0.0],
        y_end: vec![
            0.2083340149701255e-7,
            0.8333360770334713e-13,
            0.9999999791665050,
        ],
        y_end_accuracy: 1e-12,
    }
}

// ---------------------------------------------------------------------------------------

/// Van der Pol's oscillator in the unscaled form, μ = 1000:
/// `y₁' = y₂`, `y₂' = μ (1 − y₁²) y₂ − y₁`.
#[derive(Clone, Debug)]
pub struct VanDerPol {
    /// The stiffness parameter μ.
    pub mu: f64,
}

impl System for VanDerPol {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[1];
        dy[1] = self.mu * (1.0 - y[0] * y[0]) * y[1] - y[0];
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) {
        jac[1] = -2.0 * self.mu * y[0] * y[1] - 1.0;
        jac[2] = 1.0;
        jac[3] = self.mu * (1.0 - y[0] * y[0]);
    }
    fn is_autonomous(&self) -> bool {
        true
    }
}

/// Van der Pol μ = 1000 on [0, 2000] from (2, 0), the test set's `vdpolm` (Mazzia &
/// Iavernaro, *Test Set for IVP Solvers*): reference y(2000) = (1.706167732170469,
/// −8.928097010248125e−4), computed with RADAU at tolerance 1.1e−18 in quadruple
/// precision. The solution crosses one relaxation jump per 800 time units or so.
pub fn van_der_pol() -> Problem<VanDerPol> {
    Problem {
        name: "van der Pol mu=1000",
        system: VanDerPol { mu: 1000.0 },
        t0: 0.0,
        t_end: 2000.0,
        y0: vec![2.0, 0.0],
        y_end: vec![0.1706167732170469e1, -0.8928097010248125e-3],
        y_end_accuracy: 1e-13,
    }
}

// ---------------------------------------------------------------------------------------

/// HIRES, the "High Irradiance RESponse" of plant physiology (Schäfer 1975; HW II,
/// IV.10), 8 states.
#[derive(Clone, Debug)]
pub struct Hires;

impl System for Hires {
    fn dim(&self) -> usize {
        8
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = -1.71 * y[0] + 0.43 * y[1] + 8.32 * y[2] + 0.0007;
        dy[1] = 1.71 * y[0] - 8.75 * y[1];
        dy[2] = -10.03 * y[2] + 0.43 * y[3] + 0.035 * y[4];
        dy[3] = 8.32 * y[1] + 1.71 * y[2] - 1.12 * y[3];
        dy[4] = -1.745 * y[4] + 0.43 * y[5] + 0.43 * y[6];
        dy[5] = -280.0 * y[5] * y[7] + 0.69 * y[3] + 1.71 * y[4] - 0.43 * y[5] + 0.69 * y[6];
        dy[6] = 280.0 * y[5] * y[7] - 1.81 * y[6];
        dy[7] = -dy[6];
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) {
        let mut set = |i: usize, j: usize, v: f64| jac[i + 8 * j] = v;
        set(0, 0, -1.71);
        set(0, 1, 0.43);
        set(0, 2, 8.32);
        set(1, 0, 1.71);
        set(1, 1, -8.75);
        set(2, 2, -10.03);
        set(2, 3, 0.43);
        set(2, 4, 0.035);
        set(3, 1, 8.32);
        set(3, 2, 1.71);
        set(3, 3, -1.12);
        set(4, 4, -1.745);
        set(4, 5, 0.43);
        set(4, 6, 0.43);
        set(5, 3, 0.69);
        set(5, 4, 1.71);
        set(5, 5, -0.43 - 280.0 * y[7]);
        set(5, 6, 0.69);
        set(5, 7, -280.0 * y[5]);
        set(6, 5, 280.0 * y[7]);
        set(6, 6, -1.81);
        set(6, 7, 280.0 * y[5]);
        set(7, 5, -280.0 * y[7]);
        set(7, 6, 1.81);
        set(7, 7, -280.0 * y[5]);
    }
    fn is_autonomous(&self) -> bool {
        true
    }
}

/// HIRES on [0, 321.8122], the test set's `hires` (Mazzia & Iavernaro, *Test Set for IVP
/// Solvers*), reference computed with RADAU5 at tolerance 1.1e−18 in quadruple precision.
pub fn hires() -> Problem<Hires> {
    Problem {
        name: "HIRES",
        system: Hires,
        t0: 0.0,
        t_end: 321.8122,
        y0: vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0057],
        y_end: vec![
            0.7371312573325668e-3,
            0.1442485726316185e-3,
            0.5888729740967575e-4,
            0.1175651343283149e-2,
            0.2386356198831331e-2,
            0.6238968252742796e-2,
            0.2849998395185769e-2,
            0.2850001604814231e-2,
        ],
        y_end_accuracy: 1e-13,
    }
}

// ---------------------------------------------------------------------------------------

/// A forced system whose forcing switches on at a breakpoint, where [`System::enter_piece`]
/// also resets a state, with exact solution:
///
/// ```text
/// y₁' = −2 y₁ + F            (slow response)
/// y₂' = −1000 (y₂ − F)        (stiff response)
/// y₃' = 1                    (a clock, reset to 0 at the switch)
/// F = 0 before t_s = 0.37, 1 from t_s on
/// ```
///
/// The forcing is chosen by `enter_piece`, not by comparing t inside `rhs`, so a stage of
/// a step that straddled t_s would see the wrong regime. `entered` records every time
/// `enter_piece` was called.
#[derive(Clone, Debug)]
pub struct Switched {
    /// The switching time t_s.
    pub t_switch: f64,
    /// Current forcing F.
    pub forcing: f64,
    /// Times at which `enter_piece` was called, in order.
    pub entered: Vec<f64>,
    switch: [f64; 1],
}

impl Switched {
    /// The exact solution from y(0) = (1, 1, 0), right-continuous at the switch (y₃ = 0
    /// there).
    pub fn exact(&self, t: f64) -> Vec<f64> {
        let ts = self.t_switch;
        if t < ts {
            self.exact_before_switch(t)
        } else {
            let (y1s, y2s) = ((-2.0 * ts).exp(), (-1000.0 * ts).exp());
            let s = t - ts;
            vec![
                0.5 + (y1s - 0.5) * (-2.0 * s).exp(),
                1.0 + (y2s - 1.0) * (-1000.0 * s).exp(),
                s,
            ]
        }
    }
}

impl Switched {
    /// The solution of the first regime, for `t ≤ t_switch`: at `t_switch` this is the
    /// state arriving at the switch, before `enter_piece` resets y₃.
    pub fn exact_before_switch(&self, t: f64) -> Vec<f64> {
        vec![(-2.0 * t).exp(), (-1000.0 * t).exp(), t]
    }
}

impl System for Switched {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = -2.0 * y[0] + self.forcing;
        dy[1] = -1000.0 * (y[1] - self.forcing);
        dy[2] = 1.0;
    }
    fn jacobian(&self, _t: f64, _y: &[f64], jac: &mut [f64]) {
        jac[0] = -2.0;
        jac[4] = -1000.0;
    }
    fn is_autonomous(&self) -> bool {
        // Within a piece f does not depend on t; the switch happens in enter_piece.
        true
    }
    fn breakpoints(&self) -> &[f64] {
        &self.switch
    }
    fn enter_piece(&mut self, t: f64, y: &mut [f64]) {
        self.entered.push(t);
        if t >= self.t_switch {
            self.forcing = 1.0;
            y[2] = 0.0;
        } else {
            self.forcing = 0.0;
        }
    }
}

/// Sensitivity with respect to the switching time t_s, which moves the breakpoint and
/// the reset of y₃ with it.
impl Sensitivities<3, 1> for Switched {
    fn rhs_dual(&self, _t: f64, y: &[Dual<1>; 3], dy: &mut [Dual<1>; 3]) {
        dy[0] = y[0] * -2.0 + self.forcing;
        dy[1] = (y[1] - self.forcing) * -1000.0;
        dy[2] = Dual::splat(1.0);
    }
    fn jacobian_dual(&self, _t: f64, _y: &[Dual<1>; 3], jac: &mut [[Dual<1>; 3]; 3]) {
        jac[0][0] = Dual::splat(-2.0);
        jac[1][1] = Dual::splat(-1000.0);
    }
    fn breakpoint_sensitivity(&self, _k: usize) -> [f64; 1] {
        [1.0]
    }
    fn enter_piece_dual(&mut self, t: f64, y: &mut [Dual<1>; 3]) {
        let mut v = y.map(|d| d.re);
        self.enter_piece(t, &mut v);
        if t >= self.t_switch {
            // y₃ = 0 whatever it was: its derivatives are zero too.
            y[2] = Dual::splat(0.0);
        }
        for (d, x) in y.iter_mut().zip(v) {
            d.re = x;
        }
    }
}

/// [`Switched`] on [0, 1] with the switch at 0.37.
pub fn switched() -> Problem<Switched> {
    let system = Switched {
        t_switch: 0.37,
        forcing: 0.0,
        entered: Vec::new(),
        switch: [0.37],
    };
    let y_end = system.exact(1.0);
    Problem {
        name: "switched forcing",
        system,
        t0: 0.0,
        t_end: 1.0,
        y0: vec![1.0, 1.0, 0.0],
        y_end,
        y_end_accuracy: 1e-15,
    }
}

// ---------------------------------------------------------------------------------------

/// y' = y², y(0) = 1: y = 1/(1 − t) blows up at t = 1.
#[derive(Clone, Debug)]
pub struct BlowUp;

impl System for BlowUp {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = y[0] * y[0];
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) {
        jac[0] = 2.0 * y[0];
    }
    fn is_autonomous(&self) -> bool {
        true
    }
}

/// [`BlowUp`] asked to run to t = 2, past the singularity; `y_end` is NaN.
pub fn blow_up() -> Problem<BlowUp> {
    Problem {
        name: "blow-up",
        system: BlowUp,
        t0: 0.0,
        t_end: 2.0,
        y0: vec![1.0],
        y_end: vec![f64::NAN],
        y_end_accuracy: 0.0,
    }
}

// ---------------------------------------------------------------------------------------

/// The 1-D Brusselator with diffusion (HW II, IV.10, `BRUSS`, as an ODE after the method
/// of lines), a scalable stiff system of `2·grid` states, interleaved `(u₁, v₁, u₂, v₂, …)`:
///
/// ```text
/// u_i' = 1 + u_i² v_i − 4 u_i + α (N+1)² (u_{i−1} − 2u_i + u_{i+1})
/// v_i' = 3 u_i − u_i² v_i      + α (N+1)² (v_{i−1} − 2v_i + v_{i+1})
/// ```
///
/// with α = 1/50, boundary values u = 1, v = 3. Used to time the linear algebra at sizes
/// around the arm model's 12 states and beyond.
#[derive(Clone, Debug)]
pub struct Brusselator {
    /// Number of interior grid points N.
    pub grid: usize,
}

impl Brusselator {
    fn coupling(&self) -> f64 {
        let n1 = (self.grid + 1) as f64;
        n1 * n1 / 50.0
    }
}

impl System for Brusselator {
    fn dim(&self) -> usize {
        2 * self.grid
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        let n = self.grid;
        let c = self.coupling();
        for i in 0..n {
            let (u, v) = (y[2 * i], y[2 * i + 1]);
            let (ul, vl) = if i == 0 {
                (1.0, 3.0)
            } else {
                (y[2 * i - 2], y[2 * i - 1])
            };
            let (ur, vr) = if i + 1 == n {
                (1.0, 3.0)
            } else {
                (y[2 * i + 2], y[2 * i + 3])
            };
            dy[2 * i] = 1.0 + u * u * v - 4.0 * u + c * (ul - 2.0 * u + ur);
            dy[2 * i + 1] = 3.0 * u - u * u * v + c * (vl - 2.0 * v + vr);
        }
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) {
        let n = self.grid;
        let m = 2 * n;
        let c = self.coupling();
        for i in 0..n {
            let (u, v) = (y[2 * i], y[2 * i + 1]);
            let (iu, iv) = (2 * i, 2 * i + 1);
            jac[iu + m * iu] = 2.0 * u * v - 4.0 - 2.0 * c;
            jac[iu + m * iv] = u * u;
            jac[iv + m * iu] = 3.0 - 2.0 * u * v;
            jac[iv + m * iv] = -u * u - 2.0 * c;
            if i > 0 {
                jac[iu + m * (iu - 2)] = c;
                jac[iv + m * (iv - 2)] = c;
            }
            if i + 1 < n {
                jac[iu + m * (iu + 2)] = c;
                jac[iv + m * (iv + 2)] = c;
            }
        }
    }
    fn is_autonomous(&self) -> bool {
        true
    }
}

/// The Brusselator with `grid` points on [0, 10] from `u = 1 + sin(2π x)`, `v = 3`. No
/// reference solution: `y_end` is empty (compare methods against each other).
pub fn brusselator(grid: usize) -> Problem<Brusselator> {
    let y0 = (0..grid)
        .flat_map(|i| {
            let x = (i + 1) as f64 / (grid + 1) as f64;
            [1.0 + (2.0 * std::f64::consts::PI * x).sin(), 3.0]
        })
        .collect();
    Problem {
        name: "Brusselator",
        system: Brusselator { grid },
        t0: 0.0,
        t_end: 10.0,
        y0,
        y_end: Vec::new(),
        y_end_accuracy: f64::NAN,
    }
}
