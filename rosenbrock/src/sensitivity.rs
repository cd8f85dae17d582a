//! Forward sensitivities: the derivatives of a solution with respect to `P` parameters,
//! by differentiating the discrete Rosenbrock scheme itself.
//!
//! # The scheme, and why this one
//!
//! A Rosenbrock step from `(t, y)` of size `h` computes stages
//! `W u_i = f(t + c_i h, y + Σ a_ij u_j) + Σ (c_ij/h) u_j + h d_i ∂f/∂t` with
//! `W = I/(hγ) − J(t, y)` and `y_new = y + Σ m_j u_j`. [`Rosenbrock::integrate_sensitivities`]
//! runs that very arithmetic (`step::stages`, written once over
//! [`lanes::Real`]) over [`lanes::Dual`] numbers: every state component carries its
//! derivatives `S = ∂y/∂p` along the `P` parameter directions. Differentiating the
//! stage equation with h held fixed gives
//!
//! `W du_i = f_y dY_i + f_p + Σ (c_ij/h) du_j + h d_i d(∂f/∂t) + dJ u_i`,
//!
//! where `dJ = J_y[S] + J_p` is the directional derivative of the Jacobian: the system's
//! Jacobian evaluated over dual numbers supplies it, its f over dual numbers supplies
//! `f_y dY_i + f_p`, and the driver forms `dJ u_i` and solves with the one real LU of the
//! step. This is internal numerical differentiation (Bock, 1981): the gradient is the
//! exact derivative of the computed solution for the computed step sequence, so it
//! agrees with a finite difference of two solves run on the same steps to rounding,
//! and it converges to the derivative of the exact solution at the method's order (for
//! a Rosenbrock method with the exact Jacobian, differentiating the step is applying the
//! method to the variational equations with their exact Jacobian).
//!
//! The alternative, integrating the augmented system `(y, S)` as one system, needs the
//! same second-order terms for its Jacobian (its lower-left block is `∂(J S + f_p)/∂y`)
//! and one LU of size N(P+1), or loses the method's order with an approximate one.
//!
//! # Step control
//!
//! [`SensitivityControl::ValuesOnly`] lets the values alone choose the steps: the value
//! part of every number is then bitwise the plain solve's, and the derivatives are
//! exactly those of the computed solution. That is not enough for a useful gradient at
//! a practical tolerance: steps that resolve y need not resolve ∂y/∂p (an onset's
//! sensitivity has its own fast transient). [`SensitivityControl::Included`] adds the
//! derivatives' error estimates to the error norm, as CVODES does with `errconS`, which
//! keeps the order and the accuracy of the gradient at the price of more steps.
//!
//! Cost per step: each of the `P` directions adds one dual f evaluation's derivative
//! part per stage (about 2P flops per multiplication), one matrix-vector product with
//! `dJ` and one solve with the existing LU; no extra factorisation.
//!
//! # Breakpoints that move
//!
//! A breakpoint `τ(p)` (an onset time, say) where f switches from `f⁻` to `f⁺` and the
//! state maps `y⁺ = g(y⁻, p)` moves the jump, which adds
//! `S⁺ = g_y S⁻ + g_p + (g_y f⁻ − f⁺) ∂τ/∂p` (e.g. Hairer, Nørsett & Wanner I, II.14 for
//! the variational equation; the jump term is the one of impulsive systems). The driver
//! forms `g_y f⁻` by adding `f⁻ ∂τ/∂p` to the derivatives before the system's
//! [`Sensitivities::enter_piece_dual`] maps the dual state, and subtracts `f⁺ ∂τ/∂p`
//! after it. A breakpoint's `∂τ/∂p` comes from [`Sensitivities::breakpoint_sensitivity`].
//!
//! # What is not differentiated
//!
//! Step sizes, and the sample times, are constants. The derivative of a function of a
//! sample (the range at the release sample) is that of the sample whose index the plain
//! solve chose; where a parameter change would move the choice to another sample the
//! function is not differentiable and the caller must say so.

use lanes::Dual;

use crate::control::{Control, NewF, Outcome, Vectors, Wait};
use crate::error::{ErrorKind, IntegrationError};
use crate::linalg::Backend;
use crate::options::Stats;
use crate::solver::Rosenbrock;
use crate::step;
use crate::system::System;
use crate::tableau::{DenseOutput, MAX_STAGES};

/// A [`System`] of dimension `N` whose f, ∂f/∂y and ∂f/∂t can also be evaluated over
/// dual numbers carrying derivatives along `P` parameter directions.
///
/// The system holds its own parameters; in the `_dual` methods it seeds them, so that
/// `rhs_dual`'s derivative part is `f_y · ẏ + ∂f/∂p` for the derivatives `ẏ` that `y`
/// carries. The value parts must be bitwise those of the [`System`] methods (the same
/// code over another number type does that), so that the step sequence is the plain
/// solve's.
pub trait Sensitivities<const N: usize, const P: usize>: System {
    /// f over dual numbers.
    fn rhs_dual(&self, t: f64, y: &[Dual<P>; N], dy: &mut [Dual<P>; N]);

    /// ∂f/∂y over dual numbers, column-major (`jac[j][i]` = ∂f_i/∂y_j); its derivative
    /// part is the Jacobian's directional derivative `J_y[ẏ] + J_p`. Arrives zeroed (once
    /// only, when [`System::fixed_sparsity`]).
    fn jacobian_dual(&self, t: f64, y: &[Dual<P>; N], jac: &mut [[Dual<P>; N]; N]);

    /// ∂f/∂t over dual numbers; never called for an autonomous system. The default
    /// panics: a non-autonomous system must provide it.
    fn time_derivative_dual(&self, _t: f64, _y: &[Dual<P>; N], _dfdt: &mut [Dual<P>; N]) {
        unimplemented!("a non-autonomous system's sensitivities need time_derivative_dual")
    }

    /// `jacobian_dual` and, unless [`System::is_autonomous`], `time_derivative_dual` at
    /// one point, as [`System::jacobian_and_time_derivative`]: a system whose two share
    /// work overrides it; the values must be those of the two calls, bit for bit.
    fn jacobian_and_time_derivative_dual(
        &self,
        t: f64,
        y: &[Dual<P>; N],
        jac: &mut [[Dual<P>; N]; N],
        dfdt: &mut [Dual<P>; N],
    ) {
        self.jacobian_dual(t, y, jac);
        if !self.is_autonomous() {
            self.time_derivative_dual(t, y, dfdt);
        }
    }

    /// ∂τ/∂p of breakpoint `k` of [`System::breakpoints`] (s per parameter unit): zero
    /// for a breakpoint that does not move with the parameters.
    fn breakpoint_sensitivity(&self, _k: usize) -> [f64; P] {
        [0.0; P]
    }

    /// [`System::enter_piece`] over dual numbers: switch regime and map the state with its
    /// derivatives. The default calls `enter_piece` on the values and keeps the
    /// derivatives, which is right only for a system whose `enter_piece` leaves the state
    /// alone; a system that resets state must override it.
    fn enter_piece_dual(&mut self, t: f64, y: &mut [Dual<P>; N]) {
        let mut v = y.map(|d| d.re);
        self.enter_piece(t, &mut v);
        for (d, x) in y.iter_mut().zip(v) {
            d.re = x;
        }
    }
}

/// Whether the derivatives take part in the step control.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SensitivityControl<const P: usize> {
    /// Steps chosen by the values alone: the values, the steps and the [`Stats`] are the
    /// plain solve's bit for bit, and the derivatives are the exact derivatives of that
    /// computed solution. At a loose tolerance those can be far from the derivatives of
    /// the exact solution: the steps resolve y, not ∂y/∂p (on the bundled arm at rtol
    /// 1e-6, d range/d EE.on_s came out −1042 m/s against +30.3; docs/gradients.md).
    ValuesOnly,
    /// The derivatives' error estimates join the error norm, as CVODES's `errconS` with
    /// its parameter scales `pbar`: the error of `p̄_k ∂y_i/∂p_k` is weighted as that of
    /// `y_i`, and a step must pass both the values' norm and the derivatives' RMS norm
    /// (over all i and the directions in use). The steps then differ from the plain solve's.
    Included {
        /// `p̄_k`, a typical change of parameter k (its units); 0 leaves direction k out
        /// of the norm (a spare direction).
        parameter_scale: [f64; P],
    },
}

impl Rosenbrock {
    /// Integrates `system` from `t0` to `t_end` as [`Rosenbrock::integrate_with`] does,
    /// carrying the derivatives of the state with respect to the system's `P` parameters
    /// (see the [module docs](crate::sensitivity)). `y` holds the initial value and its
    /// derivatives (`∂y₀/∂p`, often zero) and is overwritten with the final ones;
    /// `observer(t, y)` gets each sample with its derivatives. With
    /// [`SensitivityControl::ValuesOnly`] the value parts, the step sequence and the
    /// returned [`Stats`] are bitwise those of `integrate_with::<B, …>`.
    #[allow(clippy::too_many_arguments)]
    pub fn integrate_sensitivities<B, S, O, const N: usize, const P: usize>(
        &self,
        control: SensitivityControl<P>,
        system: &mut S,
        t0: f64,
        y: &mut [Dual<P>; N],
        t_end: f64,
        sample_times: &[f64],
        observer: O,
    ) -> Result<Stats, IntegrationError>
    where
        B: Backend,
        S: Sensitivities<N, P> + ?Sized,
        O: FnMut(f64, &[Dual<P>; N]),
    {
        if system.dim() != N {
            return Err(IntegrationError {
                kind: ErrorKind::InvalidInput {
                    reason: "state length differs from System::dim()",
                },
                t: t0,
                stats: Stats::default(),
            });
        }
        let autonomous = system.is_autonomous();
        let mut d = Differentiated::<B, S, O, N, P>::new(
            self,
            control,
            system,
            y,
            (t0, t_end),
            sample_times,
            observer,
        );
        let mut control = Control::new(autonomous);
        control.start(self, 0, &mut d);
        loop {
            match control.wait {
                Wait::Idle => break,
                Wait::Derivatives { f } => d.derivatives(f, autonomous),
                Wait::Probe => d.probe(control.h0),
                Wait::Hermite => d.hermite(control.t_new),
                Wait::Attempt => d.attempt(&mut control),
            }
            control.resume(self, 0, &mut d);
        }
        d.result.expect("a finished solve reports its result")
    }
}

type V<const N: usize, const P: usize> = [Dual<P>; N];

/// Dual vectors of one solve.
struct Work<const N: usize, const P: usize> {
    /// ∂f/∂y over dual numbers, column-major.
    jac: [V<N, P>; N],
    f0: V<N, P>,
    ft: V<N, P>,
    u: [V<N, P>; MAX_STAGES],
    y_stage: V<N, P>,
    f_stage: V<N, P>,
    y_new: V<N, P>,
    scratch: V<N, P>,
    q: [V<N, P>; 3],
}

/// The driver of one differentiated solve, served to one [`Control`] as its lane 0: the
/// single-solve driver's requests, over dual numbers, with the real LU of `B`.
struct Differentiated<'a, B: Backend, S: ?Sized, O, const N: usize, const P: usize> {
    solver: &'a Rosenbrock,
    control: SensitivityControl<P>,
    system: &'a mut S,
    y: &'a mut V<N, P>,
    t: f64,
    task: Option<(f64, f64)>,
    samples: &'a [f64],
    observer: O,
    lin: B,
    w: Box<Work<N, P>>,
    atol: [f64; N],
    rtol: [f64; N],
    fixed_sparsity: bool,
    f0_finite: bool,
    jacobian_finite: bool,
    time_derivative_finite: bool,
    outcome: Outcome,
    result: Option<Result<Stats, IntegrationError>>,
}

fn values<const N: usize, const P: usize>(v: &V<N, P>) -> [f64; N] {
    v.map(|d| d.re)
}

fn all_finite<const N: usize, const P: usize>(v: &V<N, P>) -> bool {
    v.iter().all(|d| d.re.is_finite())
}

/// `v ← W⁻¹ v` over dual numbers, `W = shift·I − J` with `jac` the dual J: the value
/// `x = W⁻¹ v` with the real LU of `lin`, and for each direction `W dx = dv + dJ x`
/// (the derivative of `W x = v` with the shift held fixed) with the same LU.
fn solve<B: Backend, const N: usize, const P: usize>(lin: &B, jac: &[V<N, P>; N], v: &mut V<N, P>) {
    let mut x = values(v);
    lin.solve(&mut x);
    let mut r = [0.0; N];
    for k in 0..P {
        for i in 0..N {
            r[i] = v[i].eps[k];
        }
        for (j, col) in jac.iter().enumerate() {
            let xj = x[j];
            if xj != 0.0 {
                for i in 0..N {
                    r[i] += col[i].eps[k] * xj;
                }
            }
        }
        lin.solve(&mut r);
        for i in 0..N {
            v[i].eps[k] = r[i];
        }
    }
    for i in 0..N {
        v[i].re = x[i];
    }
}

impl<'a, B, S, O, const N: usize, const P: usize> Differentiated<'a, B, S, O, N, P>
where
    B: Backend,
    S: Sensitivities<N, P> + ?Sized,
    O: FnMut(f64, &V<N, P>),
{
    fn new(
        solver: &'a Rosenbrock,
        control: SensitivityControl<P>,
        system: &'a mut S,
        y: &'a mut V<N, P>,
        task: (f64, f64),
        samples: &'a [f64],
        observer: O,
    ) -> Self {
        let (mut atol, mut rtol) = ([0.0; N], [0.0; N]);
        if solver.validate(N, task.0, task.1, samples).is_ok() {
            step::tolerances(&solver.options, &mut atol, &mut rtol);
        }
        let z = [Dual::<P>::default(); N];
        Differentiated {
            solver,
            control,
            fixed_sparsity: system.fixed_sparsity(),
            system,
            y,
            t: task.0,
            task: Some(task),
            samples,
            observer,
            lin: B::new(N),
            w: Box::new(Work {
                jac: [z; N],
                f0: z,
                ft: z,
                u: [z; MAX_STAGES],
                y_stage: z,
                f_stage: z,
                y_new: z,
                scratch: z,
                q: [z; 3],
            }),
            atol,
            rtol,
            f0_finite: true,
            jacobian_finite: true,
            time_derivative_finite: true,
            outcome: Outcome::Singular,
            result: None,
        }
    }

    /// As the single solve's: f (when asked for), J and ∂f/∂t at (t, y), over duals; the
    /// values of J go to the backend for the step's factorisation.
    fn derivatives(&mut self, f: bool, autonomous: bool) {
        let w = &mut *self.w;
        if f {
            self.system.rhs_dual(self.t, self.y, &mut w.f0);
            self.f0_finite = all_finite(&w.f0);
            if !self.f0_finite {
                return;
            }
        }
        if !self.fixed_sparsity {
            w.jac = [[Dual::default(); N]; N];
            w.ft = [Dual::default(); N];
        }
        self.system
            .jacobian_and_time_derivative_dual(self.t, self.y, &mut w.jac, &mut w.ft);
        let real = self.lin.jacobian_mut();
        for (j, col) in w.jac.iter().enumerate() {
            for (i, d) in col.iter().enumerate() {
                real[i + j * N] = d.re;
            }
        }
        self.jacobian_finite = w.jac.iter().all(all_finite);
        if self.jacobian_finite && !autonomous {
            self.time_derivative_finite = all_finite(&w.ft);
        }
    }

    /// The starting-step probe f(t + h0, y + h0 f0): values only (it sets a step size).
    fn probe(&mut self, h0: f64) {
        let (y, f0) = (values(self.y), values(&self.w.f0));
        let ys: [f64; N] = std::array::from_fn(|k| y[k] + h0 * f0[k]);
        let mut f1 = [0.0; N];
        self.system.rhs(self.t + h0, &ys, &mut f1);
        for k in 0..N {
            self.w.f_stage[k] = Dual::constant(f1[k]);
        }
    }

    /// f(t_new, y_new) for Hermite output, over duals.
    fn hermite(&mut self, t_new: f64) {
        let w = &mut *self.w;
        self.system.rhs_dual(t_new, &w.y_new, &mut w.f_stage);
    }

    /// Factorise with the control's h (values) and run the stages over duals.
    fn attempt(&mut self, control: &mut Control) {
        let solver = self.solver;
        let tab = &solver.tableau;
        let h = control.h;
        control.stats.lu_factorizations += 1;
        if self.lin.factor(1.0 / (h * tab.gamma)).is_err() {
            self.outcome = Outcome::Singular;
            return;
        }
        let count = solver.stages_per_attempt();
        let system = &*self.system;
        let lin = &self.lin;
        let w = &mut *self.w;
        let jac = &w.jac;
        let ft = (!system.is_autonomous()).then_some(&w.ft[..]);
        let evals = step::stages(
            tab,
            &solver.same_point,
            count,
            Dual::constant(self.t),
            Dual::constant(h),
            &self.y[..],
            &w.f0,
            ft,
            &mut w.u,
            &mut w.y_stage,
            &mut w.f_stage,
            &mut w.y_new,
            &mut (
                |t: Dual<P>, y: &mut [Dual<P>], f: &mut [Dual<P>]| {
                    system.rhs_dual(
                        t.re,
                        (&*y)
                            .try_into()
                            .expect("stage vectors have the system's size"),
                        f.try_into().expect("stage vectors have the system's size"),
                    )
                },
                |v: &mut [Dual<P>]| {
                    solve(lin, jac, v.try_into().expect("a stage vector"));
                },
            ),
        );
        control.count_attempt(evals, count);
        self.outcome = if !all_finite(&w.y_new) {
            Outcome::NonFinite
        } else if solver.options.fixed_step.is_some() {
            Outcome::Ok(0.0)
        } else {
            let values = step::error_norm(
                tab,
                &w.u,
                &mut w.scratch,
                &self.y[..],
                &w.y_new,
                &self.atol,
                &self.rtol,
            )
            .re;
            match self.control {
                SensitivityControl::ValuesOnly => Outcome::Ok(values),
                SensitivityControl::Included { parameter_scale } => {
                    // `scratch` holds the error estimate Σ e_j u_j with its derivatives.
                    let mut sum = 0.0;
                    for i in 0..N {
                        let sk = self.y[i].re.abs().max(w.y_new[i].re.abs()) * self.rtol[i]
                            + self.atol[i];
                        for (e, scale) in w.scratch[i].eps.iter().zip(parameter_scale) {
                            let r = e * scale / sk;
                            sum += r * r;
                        }
                    }
                    // The mean over the directions in use (scale ≠ 0), so that spare
                    // directions of a wider dual number do not dilute the norm.
                    let used = parameter_scale.iter().filter(|s| **s != 0.0).count();
                    let derivatives = (sum / (N * used).max(1) as f64).sqrt();
                    Outcome::Ok(if derivatives.is_finite() {
                        values.max(derivatives)
                    } else {
                        f64::INFINITY
                    })
                }
            }
        };
    }
}

impl<B, S, O, const N: usize, const P: usize> Vectors for Differentiated<'_, B, S, O, N, P>
where
    B: Backend,
    S: Sensitivities<N, P> + ?Sized,
    O: FnMut(f64, &V<N, P>),
{
    fn dim(&self) -> usize {
        N
    }

    fn load(&mut self, _l: usize) -> Option<(f64, f64)> {
        self.task.take()
    }

    fn t(&self, _l: usize) -> f64 {
        self.t
    }

    fn set_t(&mut self, _l: usize, t: f64) {
        self.t = t;
    }

    fn samples(&self, _l: usize) -> &[f64] {
        self.samples
    }

    fn breakpoints(&self, _l: usize) -> &[f64] {
        self.system.breakpoints()
    }

    /// The piece switch with the jump of a moving breakpoint (module docs).
    fn enter_piece(&mut self, _l: usize, t: f64) {
        let moving = self
            .system
            .breakpoints()
            .iter()
            .position(|&b| b == t)
            .map(|k| self.system.breakpoint_sensitivity(k))
            .filter(|dt| dt.iter().any(|&d| d != 0.0));
        let Some(dtau) = moving else {
            self.system.enter_piece_dual(t, self.y);
            return;
        };
        let mut f = [0.0; N];
        // f⁻: the piece that ends here.
        self.system.rhs(t, &values(self.y), &mut f);
        for (d, fk) in self.y.iter_mut().zip(f) {
            for (e, dt) in d.eps.iter_mut().zip(dtau) {
                *e += fk * dt;
            }
        }
        self.system.enter_piece_dual(t, self.y);
        // f⁺: the piece that starts here.
        self.system.rhs(t, &values(self.y), &mut f);
        for (d, fk) in self.y.iter_mut().zip(f) {
            for (e, dt) in d.eps.iter_mut().zip(dtau) {
                *e -= fk * dt;
            }
        }
    }

    fn state_finite(&self, _l: usize) -> bool {
        all_finite(self.y)
    }

    fn f0_finite(&self, _l: usize) -> bool {
        self.f0_finite
    }

    fn jacobian_finite(&self, _l: usize) -> bool {
        self.jacobian_finite
    }

    fn time_derivative_finite(&self, _l: usize) -> bool {
        self.time_derivative_finite
    }

    fn starting_probe(&self, _l: usize, cap: f64) -> (f64, f64) {
        step::starting_probe(
            &self.atol,
            &self.rtol,
            &values(self.y),
            &values(&self.w.f0),
            &[0.0; N],
            cap,
        )
    }

    fn probe_norm(&mut self, _l: usize, h0: f64) -> f64 {
        let (f1, f0) = (values(&self.w.f_stage), values(&self.w.f0));
        let diff: [f64; N] = std::array::from_fn(|k| f1[k] - f0[k]);
        let y = values(self.y);
        step::weighted_rms(&self.atol, &self.rtol, &diff, &y, &y) / h0
    }

    fn outcome(&self, _l: usize) -> Outcome {
        self.outcome
    }

    fn emit_samples(&mut self, _l: usize, t: f64, h: f64, t_new: f64, mut next: usize) -> usize {
        let w = &mut *self.w;
        match self.solver.tableau.dense {
            DenseOutput::Stages { .. } => {
                step::stage_coefficients(&self.solver.tableau, &w.u, &mut w.q)
            }
            DenseOutput::Hermite => {
                let [q0, q1, q2] = &mut w.q;
                step::hermite_coefficients(
                    h,
                    &self.y[..],
                    &w.y_new,
                    &w.f0,
                    &w.f_stage,
                    &mut [&mut q0[..], &mut q1[..], &mut q2[..]],
                );
            }
        }
        while next < self.samples.len() && self.samples[next] < t_new {
            let ts = self.samples[next];
            let [q0, q1, q2] = &w.q;
            step::dense_value(
                (ts - t) / h,
                &self.y[..],
                &w.y_new,
                [&q0[..], &q1[..], &q2[..]],
                &mut w.scratch,
            );
            (self.observer)(ts, &w.scratch);
            next += 1;
        }
        next
    }

    fn advance(&mut self, _l: usize, new_f: NewF) {
        let w = &mut *self.w;
        *self.y = w.y_new;
        if new_f != NewF::Unknown {
            std::mem::swap(&mut w.f0, &mut w.f_stage);
        }
    }

    fn emit_final(&mut self, _l: usize, t_end: f64, mut next: usize) -> usize {
        while next < self.samples.len() && self.samples[next] <= t_end {
            (self.observer)(self.samples[next], self.y);
            next += 1;
        }
        next
    }

    fn finish(&mut self, _l: usize, result: Result<Stats, IntegrationError>) {
        self.result = Some(result);
    }
}
