//! The driver of one solve: it runs the step control of `control.rs` for one task
//! and serves each of its requests at once, with the linear algebra of any [`Backend`].

use crate::control::{Control, NewF, Outcome, Vectors, Wait};
use crate::error::{ErrorKind, IntegrationError};
use crate::linalg::{Backend, Heap, Stack};
use crate::options::Stats;
use crate::solver::Rosenbrock;
use crate::step;
use crate::system::System;
use crate::tableau::{DenseOutput, MAX_STAGES};

impl Rosenbrock {
    /// Integrates `system` from `t0` to `t_end` (units of t, `t_end ≥ t0`), starting from
    /// and overwriting `y`, with heap storage sized at run time.
    ///
    /// `observer(t, y)` is called once for every time in `sample_times` (ascending) that
    /// lies in `[t0, t_end]`, in order, with the dense-output value there; samples never
    /// shorten steps. Breakpoints of the system inside `(t0, t_end)` are stepped onto
    /// exactly and [`System::enter_piece`] is called there (and at `t0`). A sample at a
    /// breakpoint sees the state after `enter_piece`, like a sample at `t0`.
    ///
    /// On failure `y` holds the last accepted state, at the error's `t`.
    pub fn integrate<S, O>(
        &self,
        system: &mut S,
        t0: f64,
        y: &mut [f64],
        t_end: f64,
        sample_times: &[f64],
        observer: O,
    ) -> Result<Stats, IntegrationError>
    where
        S: System + ?Sized,
        O: FnMut(f64, &[f64]),
    {
        self.integrate_with::<Heap, S, O>(system, t0, y, t_end, sample_times, observer)
    }

    /// As [`Rosenbrock::integrate`], for a state size `N` known at compile time: all
    /// vectors and matrices live on the stack and nothing is allocated. `N ≤ 127` (the
    /// `where` bound is nalgebra's way of saying so; concrete sizes satisfy it silently).
    pub fn integrate_sized<const N: usize, S, O>(
        &self,
        system: &mut S,
        t0: f64,
        y: &mut [f64; N],
        t_end: f64,
        sample_times: &[f64],
        observer: O,
    ) -> Result<Stats, IntegrationError>
    where
        S: System + ?Sized,
        O: FnMut(f64, &[f64]),
        nalgebra::Const<N>: nalgebra::DimMin<nalgebra::Const<N>, Output = nalgebra::Const<N>>,
    {
        self.integrate_with::<Stack<N>, S, O>(system, t0, y, t_end, sample_times, observer)
    }

    /// As [`Rosenbrock::integrate`], with the linear algebra of `B` (e.g.
    /// [`crate::linalg::MechanicalBlocks`] for a second-order system whose structure it
    /// can exploit). `y.len()` must be the backend's size.
    pub fn integrate_with<B, S, O>(
        &self,
        system: &mut S,
        t0: f64,
        y: &mut [f64],
        t_end: f64,
        sample_times: &[f64],
        observer: O,
    ) -> Result<Stats, IntegrationError>
    where
        B: Backend,
        S: System + ?Sized,
        O: FnMut(f64, &[f64]),
    {
        if system.dim() != y.len() {
            return Err(IntegrationError {
                kind: ErrorKind::InvalidInput {
                    reason: "state length differs from System::dim()",
                },
                t: t0,
                stats: Stats::default(),
            });
        }
        let autonomous = system.is_autonomous();
        let mut one = One::<B, S, O>::new(self, system, y, (t0, t_end), sample_times, observer);
        let mut control = Control::new(autonomous);
        control.start(self, 0, &mut one);
        loop {
            match control.wait {
                Wait::Idle => break,
                Wait::Derivatives { f } => one.derivatives(f, autonomous),
                Wait::Probe => one.probe(control.h0),
                Wait::Hermite => one.hermite(control.t_new),
                Wait::Attempt => one.attempt(&mut control),
            }
            control.resume(self, 0, &mut one);
        }
        one.result.expect("a finished solve reports its result")
    }
}

/// Vectors of one solve.
struct Work<B: Backend> {
    lin: B,
    /// f(t, y) at the current state.
    f0: B::Vector,
    /// ∂f/∂t at the current state.
    ft: B::Vector,
    u: [B::Vector; MAX_STAGES],
    y_stage: B::Vector,
    /// f at the last stage point, or at (t + h, y_new) for Hermite output.
    f_stage: B::Vector,
    y_new: B::Vector,
    /// Scratch: the error estimate, the probe difference, a dense-output value.
    scratch: B::Vector,
    zeros: B::Vector,
    q: [B::Vector; 3],
    atol: B::Vector,
    rtol: B::Vector,
}

/// The driver of one solve: the caller's state and the system, served to one
/// [`Control`] as its lane 0.
struct One<'a, B: Backend, S: ?Sized, O> {
    solver: &'a Rosenbrock,
    system: &'a mut S,
    y: &'a mut [f64],
    t: f64,
    /// The task, until the control loads it.
    task: Option<(f64, f64)>,
    samples: &'a [f64],
    observer: O,
    w: Work<B>,
    /// `System::fixed_sparsity`: J and ∂f/∂t are zeroed once, here at the start.
    fixed_sparsity: bool,
    f0_finite: bool,
    jacobian_finite: bool,
    time_derivative_finite: bool,
    outcome: Outcome,
    result: Option<Result<Stats, IntegrationError>>,
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl<'a, B: Backend, S: System + ?Sized, O: FnMut(f64, &[f64])> One<'a, B, S, O> {
    fn new(
        solver: &'a Rosenbrock,
        system: &'a mut S,
        y: &'a mut [f64],
        task: (f64, f64),
        samples: &'a [f64],
        observer: O,
    ) -> Self {
        let lin = B::new(y.len());
        let z = lin.zeros();
        let (mut atol, mut rtol) = (z.clone(), z.clone());
        if solver.validate(y.len(), task.0, task.1, samples).is_ok() {
            step::tolerances(&solver.options, atol.as_mut(), rtol.as_mut());
        }
        let w = Work {
            f0: z.clone(),
            ft: z.clone(),
            u: std::array::from_fn(|_| z.clone()),
            y_stage: z.clone(),
            f_stage: z.clone(),
            y_new: z.clone(),
            scratch: z.clone(),
            q: std::array::from_fn(|_| z.clone()),
            atol,
            rtol,
            zeros: z,
            lin,
        };
        One {
            solver,
            fixed_sparsity: system.fixed_sparsity(),
            system,
            y,
            t: task.0,
            task: Some(task),
            samples,
            observer,
            w,
            f0_finite: true,
            jacobian_finite: true,
            time_derivative_finite: true,
            outcome: Outcome::Singular,
            result: None,
        }
    }

    /// f (when asked for), J and ∂f/∂t at (t, y). J and ∂f/∂t are not evaluated after
    /// a non-finite f (the control stops there), and ∂f/∂t is not checked after a
    /// non-finite J.
    fn derivatives(&mut self, f: bool, autonomous: bool) {
        let w = &mut self.w;
        if f {
            self.system.rhs(self.t, self.y, w.f0.as_mut());
            self.f0_finite = all_finite(w.f0.as_ref());
            if !self.f0_finite {
                return;
            }
        }
        let jac = w.lin.jacobian_mut();
        if !self.fixed_sparsity {
            jac.fill(0.0);
            w.ft.as_mut().fill(0.0);
        }
        self.system
            .jacobian_and_time_derivative(self.t, self.y, w.f0.as_ref(), jac, w.ft.as_mut());
        self.jacobian_finite = all_finite(w.lin.jacobian());
        if self.jacobian_finite && !autonomous {
            self.time_derivative_finite = all_finite(w.ft.as_ref());
        }
    }

    /// The starting-step probe f(t + h0, y + h0 f0), into `f_stage`.
    fn probe(&mut self, h0: f64) {
        let w = &mut self.w;
        let (ys, f0) = (w.y_stage.as_mut(), w.f0.as_ref());
        for k in 0..ys.len() {
            ys[k] = self.y[k] + h0 * f0[k];
        }
        self.system
            .rhs(self.t + h0, w.y_stage.as_ref(), w.f_stage.as_mut());
    }

    /// f(t_new, y_new) for Hermite output, into `f_stage`.
    fn hermite(&mut self, t_new: f64) {
        let w = &mut self.w;
        self.system.rhs(t_new, w.y_new.as_ref(), w.f_stage.as_mut());
    }

    /// Factorise with the control's h and run the stages.
    fn attempt(&mut self, control: &mut Control) {
        let solver = self.solver;
        let tab = &solver.tableau;
        let h = control.h;
        let w = &mut self.w;
        control.stats.lu_factorizations += 1;
        if w.lin.factor(1.0 / (h * tab.gamma)).is_err() {
            self.outcome = Outcome::Singular;
            return;
        }
        let count = solver.stages_per_attempt();
        let system = &*self.system;
        let lin = &w.lin;
        let ft = (!system.is_autonomous()).then_some(w.ft.as_ref());
        let evals = step::stages(
            tab,
            &solver.same_point,
            count,
            self.t,
            h,
            self.y,
            w.f0.as_ref(),
            ft,
            &mut w.u,
            w.y_stage.as_mut(),
            w.f_stage.as_mut(),
            w.y_new.as_mut(),
            &mut (
                |t, y: &mut [f64], f: &mut [f64]| system.rhs(t, y, f),
                |v: &mut [f64]| lin.solve(v),
            ),
        );
        control.count_attempt(evals, count);
        self.outcome = if !all_finite(w.y_new.as_ref()) {
            Outcome::NonFinite
        } else if solver.options.fixed_step.is_some() {
            Outcome::Ok(0.0)
        } else {
            Outcome::Ok(step::error_norm(
                tab,
                &w.u,
                w.scratch.as_mut(),
                self.y,
                w.y_new.as_ref(),
                w.atol.as_ref(),
                w.rtol.as_ref(),
            ))
        };
    }
}

impl<B: Backend, S: System + ?Sized, O: FnMut(f64, &[f64])> Vectors for One<'_, B, S, O> {
    fn dim(&self) -> usize {
        self.y.len()
    }

    fn load(&mut self, _l: usize) -> Option<(f64, f64)> {
        // The caller's y is the initial state.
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

    fn enter_piece(&mut self, _l: usize, t: f64) {
        self.system.enter_piece(t, self.y);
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
        let w = &self.w;
        step::starting_probe(
            w.atol.as_ref(),
            w.rtol.as_ref(),
            self.y,
            w.f0.as_ref(),
            w.zeros.as_ref(),
            cap,
        )
    }

    fn probe_norm(&mut self, _l: usize, h0: f64) -> f64 {
        let w = &mut self.w;
        let (diff, f1, f0) = (w.scratch.as_mut(), w.f_stage.as_ref(), w.f0.as_ref());
        for k in 0..diff.len() {
            diff[k] = f1[k] - f0[k];
        }
        step::weighted_rms(
            w.atol.as_ref(),
            w.rtol.as_ref(),
            w.scratch.as_ref(),
            self.y,
            self.y,
        ) / h0
    }

    fn outcome(&self, _l: usize) -> Outcome {
        self.outcome
    }

    fn emit_samples(&mut self, _l: usize, t: f64, h: f64, t_new: f64, mut next: usize) -> usize {
        let w = &mut self.w;
        match self.solver.tableau.dense {
            DenseOutput::Stages { .. } => {
                step::stage_coefficients(&self.solver.tableau, &w.u, &mut w.q)
            }
            DenseOutput::Hermite => {
                let [q0, q1, q2] = &mut w.q;
                step::hermite_coefficients(
                    h,
                    self.y,
                    w.y_new.as_ref(),
                    w.f0.as_ref(),
                    w.f_stage.as_ref(),
                    &mut [q0.as_mut(), q1.as_mut(), q2.as_mut()],
                );
            }
        }
        while next < self.samples.len() && self.samples[next] < t_new {
            let ts = self.samples[next];
            let [q0, q1, q2] = &w.q;
            step::dense_value(
                (ts - t) / h,
                self.y,
                w.y_new.as_ref(),
                [q0.as_ref(), q1.as_ref(), q2.as_ref()],
                w.scratch.as_mut(),
            );
            (self.observer)(ts, w.scratch.as_ref());
            next += 1;
        }
        next
    }

    fn advance(&mut self, _l: usize, new_f: NewF) {
        let w = &mut self.w;
        self.y.copy_from_slice(w.y_new.as_ref());
        if new_f != NewF::Unknown {
            // The last stage's f and the Hermite evaluation both sit in f_stage.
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
