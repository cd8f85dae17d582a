//! The stepping core shared by all methods and both storage back-ends.

use crate::error::{ErrorKind, IntegrationError};
use crate::linalg::{Backend, Heap, Stack};
use crate::options::{Options, Stats};
use crate::tableau::{DenseOutput, Method, Tableau, MAX_STAGES};
use crate::System;

/// A Rosenbrock integrator: a method's table plus options. Cheap to share; every solve
/// allocates (or, on the stack path, reserves) its own workspace.
#[derive(Clone, Debug)]
pub struct Rosenbrock {
    pub(crate) tableau: Tableau,
    pub(crate) options: Options,
    /// `same_point[i]`: stage i is evaluated at the same (t, Y) as stage i − 1, so its f
    /// value is reused (ROS3P's stage 3).
    pub(crate) same_point: [bool; MAX_STAGES],
    /// Stages needed for the solution and the dense output alone; fixed-step solves skip
    /// the stages that only serve the error estimate (Rosenbrock23's third).
    pub(crate) fixed_stages: usize,
}

/// Consecutive rejected steps after which the step size is declared too small.
pub(crate) const MAX_REJECTIONS: usize = 40;

/// State of the step-size controller within one piece.
struct Controller {
    /// Accepted steps in this piece.
    accepted: usize,
    /// Step size and error of the last accepted step, for Gustafsson's predictor.
    h_acc: f64,
    err_acc: f64,
    /// The previous attempt was rejected: do not grow the step now.
    rejected: bool,
}

/// Vectors of one solve.
struct Work<B: Backend> {
    lin: B,
    /// f(t, y) at the current state, valid when `f0_valid`.
    f0: B::Vector,
    f0_valid: bool,
    /// ∂f/∂t at the current state; with J, valid when `jac_valid`.
    ft: B::Vector,
    jac_valid: bool,
    u: [B::Vector; MAX_STAGES],
    y_stage: B::Vector,
    f_stage: B::Vector,
    y_new: B::Vector,
    /// Scratch: the error vector, f(t + h, y_new) for Hermite output, interpolated states.
    scratch: B::Vector,
    q: [B::Vector; 3],
}

impl<B: Backend> Work<B> {
    fn new(n: usize) -> Self {
        let lin = B::new(n);
        let z = lin.zeros();
        Work {
            f0: z.clone(),
            f0_valid: false,
            ft: z.clone(),
            jac_valid: false,
            u: std::array::from_fn(|_| z.clone()),
            y_stage: z.clone(),
            f_stage: z.clone(),
            y_new: z.clone(),
            scratch: z.clone(),
            q: std::array::from_fn(|_| z.clone()),
            lin,
        }
    }
}

/// Why a step attempt produced no usable result.
enum StepFailure {
    Singular,
    NonFinite,
}

/// Everything a running solve needs besides its workspace.
struct Run<'a, S: ?Sized, O> {
    solver: &'a Rosenbrock,
    system: &'a mut S,
    samples: &'a [f64],
    next_sample: usize,
    observer: O,
    stats: Stats,
    autonomous: bool,
}

impl Rosenbrock {
    /// A solver for one of the built-in methods.
    pub fn new(method: Method, options: Options) -> Self {
        Self::with_tableau(method.tableau(), options)
    }

    /// A solver for any table in transformed form (see [`crate::tableau`]).
    pub fn with_tableau(tableau: Tableau, options: Options) -> Self {
        let s = tableau.stages;
        assert!(
            (1..=MAX_STAGES).contains(&s),
            "stages must be in 1..={MAX_STAGES}"
        );
        let mut same_point = [false; MAX_STAGES];
        for i in 1..s {
            same_point[i] = tableau.c[i] == tableau.c[i - 1]
                && tableau.a[i][i - 1] == 0.0
                && tableau.a[i][..i - 1] == tableau.a[i - 1][..i - 1];
        }
        let dense_uses = |j: usize| match &tableau.dense {
            DenseOutput::Stages { rows, h } => h[..*rows].iter().any(|row| row[j] != 0.0),
            DenseOutput::Hermite => false,
        };
        let fixed_stages = (0..s)
            .rev()
            .find(|&j| tableau.m[j] != 0.0 || dense_uses(j))
            .map_or(s, |j| j + 1);
        Rosenbrock {
            tableau,
            options,
            same_point,
            fixed_stages,
        }
    }

    /// The method's table.
    pub fn tableau(&self) -> &Tableau {
        &self.tableau
    }

    /// The options.
    pub fn options(&self) -> &Options {
        &self.options
    }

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
        self.run::<B, S, O>(system, t0, y, t_end, sample_times, observer)
    }

    fn run<B, S, O>(
        &self,
        system: &mut S,
        t0: f64,
        y: &mut [f64],
        t_end: f64,
        samples: &[f64],
        observer: O,
    ) -> Result<Stats, IntegrationError>
    where
        B: Backend,
        S: System + ?Sized,
        O: FnMut(f64, &[f64]),
    {
        let n = y.len();
        let invalid = |reason| IntegrationError {
            kind: ErrorKind::InvalidInput { reason },
            t: t0,
            stats: Stats::default(),
        };
        if system.dim() != n {
            return Err(invalid("state length differs from System::dim()"));
        }
        self.validate(n, t0, t_end, samples).map_err(invalid)?;

        let mut work = Work::<B>::new(n);
        let mut run = Run {
            solver: self,
            autonomous: system.is_autonomous(),
            system,
            samples,
            next_sample: samples.partition_point(|&s| s < t0),
            observer,
            stats: Stats::default(),
        };
        let mut t = t0;
        run.system.enter_piece(t, y);
        loop {
            if !y.iter().all(|v| v.is_finite()) {
                return Err(run.fail(t, ErrorKind::NonFiniteState { what: "state" }));
            }
            // The piece ends at the first breakpoint after t, or at t_end. Breakpoints
            // are looked up afresh because enter_piece may change them.
            let end = run
                .system
                .breakpoints()
                .iter()
                .copied()
                .find(|&b| b > t && b < t_end)
                .unwrap_or(t_end);
            work.f0_valid = false;
            work.jac_valid = false;
            if end > t {
                match self.options.fixed_step {
                    Some(h) => run.fixed_piece(&mut work, &mut t, y, end, h)?,
                    None => run.adaptive_piece(&mut work, &mut t, y, end)?,
                }
            }
            t = end;
            if end >= t_end {
                break;
            }
            run.system.enter_piece(t, y);
        }
        // Samples at t_end itself: the final state.
        while run.next_sample < samples.len() && samples[run.next_sample] <= t_end {
            (run.observer)(samples[run.next_sample], y);
            run.next_sample += 1;
        }
        Ok(run.stats)
    }

    pub(crate) fn validate(
        &self,
        n: usize,
        t0: f64,
        t_end: f64,
        samples: &[f64],
    ) -> Result<(), &'static str> {
        let o = &self.options;
        if !t0.is_finite() || !t_end.is_finite() {
            return Err("t0 and t_end must be finite");
        }
        if t_end < t0 {
            return Err("t_end must not be before t0 (integration runs forward)");
        }
        if !samples.windows(2).all(|w| w[0] <= w[1]) || samples.iter().any(|s| s.is_nan()) {
            return Err("sample times must be ascending and not NaN");
        }
        if !o.rtol.valid(n, |r| (0.0..1.0).contains(&r)) {
            return Err("rtol must be in [0, 1), with one value per component if a vector");
        }
        if !o.atol.valid(n, |a| a > 0.0 && a.is_finite()) {
            return Err("atol must be positive and finite, one value per component if a vector");
        }
        if !(o.h_min >= 0.0 && o.h_max > 0.0 && o.h_min <= o.h_max) {
            return Err("need 0 <= h_min <= h_max and h_max > 0");
        }
        if let Some(h) = o.h0 {
            if !(h > 0.0 && h.is_finite()) {
                return Err("h0 must be positive and finite");
            }
        }
        if let Some(h) = o.fixed_step {
            if !(h > 0.0 && h.is_finite()) {
                return Err("fixed_step must be positive and finite");
            }
        }
        if !(o.safety > 0.0
            && o.safety <= 1.0
            && o.fac_min > 0.0
            && o.fac_min < 1.0
            && o.fac_max > 1.0)
        {
            return Err("need 0 < safety <= 1, 0 < fac_min < 1 < fac_max");
        }
        Ok(())
    }
}

/// fac = h / h_new after an attempt of size `h` with error norm `err`: from the error
/// alone, bounded so that h_new ∈ [fac_min h, fac_max h]; for an accepted step with a
/// `previous` accepted one (its h and error), Gustafsson's predictive controller (HW II,
/// IV.8, eq. (8.21)), as in rodas.f: also the error trend of the last two accepted
/// steps, taking the more cautious proposal. `expo` = the tableau's error exponent.
/// Shared by the scalar and the lane drivers, which must agree bit for bit.
pub(crate) fn step_factor(
    o: &Options,
    expo: f64,
    err: f64,
    h: f64,
    previous: Option<(f64, f64)>,
) -> f64 {
    let bound = |f: f64| f.clamp(1.0 / o.fac_max, 1.0 / o.fac_min);
    let mut fac = bound(err.powf(expo) / o.safety);
    if err <= 1.0 {
        if let Some((h_acc, err_acc)) = previous {
            let gus = (h_acc / h) * (err * err / err_acc).powf(expo) / o.safety;
            fac = fac.max(bound(gus));
        }
    }
    fac
}

/// `sum_k (x_k / (atol_k + rtol_k max(|a_k|, |b_k|)))²`, averaged, square-rooted.
pub(crate) fn weighted_rms(o: &Options, x: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let n = x.len();
    let mut sum = 0.0;
    for k in 0..n {
        let sk = o.atol.at(k) + o.rtol.at(k) * a[k].abs().max(b[k].abs());
        let r = x[k] / sk;
        sum += r * r;
    }
    (sum / n as f64).sqrt()
}

impl<S, O> Run<'_, S, O>
where
    S: System + ?Sized,
    O: FnMut(f64, &[f64]),
{
    fn fail(&self, t: f64, kind: ErrorKind) -> IntegrationError {
        IntegrationError {
            kind,
            t,
            stats: self.stats,
        }
    }

    /// Makes f(t, y), J(t, y) and ∂f/∂t(t, y) available.
    fn prepare<B: Backend>(
        &mut self,
        w: &mut Work<B>,
        t: f64,
        y: &[f64],
    ) -> Result<(), IntegrationError> {
        if !w.f0_valid {
            self.system.rhs(t, y, w.f0.as_mut());
            self.stats.rhs_evals += 1;
            if !w.f0.as_ref().iter().all(|v| v.is_finite()) {
                return Err(self.fail(t, ErrorKind::NonFiniteState { what: "f(t, y)" }));
            }
            w.f0_valid = true;
        }
        if !w.jac_valid {
            let jac = w.lin.jacobian_mut();
            jac.fill(0.0);
            self.system.jacobian(t, y, jac);
            self.stats.jacobian_evals += 1;
            if !w.lin.jacobian().iter().all(|v| v.is_finite()) {
                return Err(self.fail(t, ErrorKind::NonFiniteState { what: "Jacobian" }));
            }
            if !self.autonomous {
                self.system
                    .time_derivative(t, y, w.f0.as_ref(), w.ft.as_mut());
                self.stats.time_derivative_evals += 1;
                if !w.ft.as_ref().iter().all(|v| v.is_finite()) {
                    return Err(self.fail(t, ErrorKind::NonFiniteState { what: "df/dt" }));
                }
            }
            w.jac_valid = true;
        }
        Ok(())
    }

    /// Computes the first `stages` stages of a step of size `h` from (t, y) and, from
    /// them, `y_new`. Needs `prepare` first.
    fn attempt<B: Backend>(
        &mut self,
        w: &mut Work<B>,
        t: f64,
        y: &[f64],
        h: f64,
        stages: usize,
    ) -> Result<(), StepFailure> {
        let tab = &self.solver.tableau;
        let n = y.len();
        self.stats.lu_factorizations += 1;
        w.lin
            .factor(1.0 / (h * tab.gamma))
            .map_err(|_| StepFailure::Singular)?;
        let use_ft = !self.autonomous;
        for i in 0..stages {
            if i > 0 && !self.solver.same_point[i] {
                let ys = w.y_stage.as_mut();
                ys.copy_from_slice(y);
                for j in 0..i {
                    let a = tab.a[i][j];
                    if a != 0.0 {
                        let uj = w.u[j].as_ref();
                        for k in 0..n {
                            ys[k] += a * uj[k];
                        }
                    }
                }
                self.system
                    .rhs(t + tab.c[i] * h, w.y_stage.as_ref(), w.f_stage.as_mut());
                self.stats.rhs_evals += 1;
            }
            let (done, rest) = w.u.split_at_mut(i);
            let ui = rest[0].as_mut();
            ui.copy_from_slice(if i == 0 {
                w.f0.as_ref()
            } else {
                w.f_stage.as_ref()
            });
            for (j, uj) in done.iter().enumerate() {
                let c = tab.c_mat[i][j] / h;
                if c != 0.0 {
                    let uj = uj.as_ref();
                    for k in 0..n {
                        ui[k] += c * uj[k];
                    }
                }
            }
            if use_ft && tab.d[i] != 0.0 {
                let hd = h * tab.d[i];
                let ft = w.ft.as_ref();
                for k in 0..n {
                    ui[k] += hd * ft[k];
                }
            }
            w.lin.solve(ui);
            self.stats.linear_solves += 1;
        }
        let yn = w.y_new.as_mut();
        if tab.fsal && stages == tab.stages {
            // The last stage point is y_new; copying it makes the f reuse exact.
            yn.copy_from_slice(w.y_stage.as_ref());
        } else {
            yn.copy_from_slice(y);
            for j in 0..stages {
                let m = tab.m[j];
                if m != 0.0 {
                    let uj = w.u[j].as_ref();
                    for k in 0..n {
                        yn[k] += m * uj[k];
                    }
                }
            }
        }
        if yn.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(StepFailure::NonFinite)
        }
    }

    /// Weighted RMS norm of the error estimate of the last attempt.
    fn error_norm<B: Backend>(&self, w: &mut Work<B>, y: &[f64]) -> f64 {
        let tab = &self.solver.tableau;
        let n = y.len();
        let err = w.scratch.as_mut();
        err.fill(0.0);
        for j in 0..tab.stages {
            let e = tab.e[j];
            if e != 0.0 {
                let uj = w.u[j].as_ref();
                for k in 0..n {
                    err[k] += e * uj[k];
                }
            }
        }
        let norm = weighted_rms(
            &self.solver.options,
            w.scratch.as_ref(),
            y,
            w.y_new.as_ref(),
        );
        if norm.is_finite() {
            norm
        } else {
            f64::INFINITY
        }
    }

    /// Accepts the attempt from (t, y) to (t_new, y_new): feeds the observer every sample
    /// in [t, t_new) from the dense output, then moves the state.
    #[allow(clippy::too_many_arguments)]
    fn accept<B: Backend>(
        &mut self,
        w: &mut Work<B>,
        t: f64,
        y: &mut [f64],
        h: f64,
        t_new: f64,
        stages_run: usize,
    ) {
        let tab = &self.solver.tableau;
        let n = y.len();
        self.stats.accepted += 1;
        let have_fsal = tab.fsal && stages_run == tab.stages;
        let wants_samples =
            self.next_sample < self.samples.len() && self.samples[self.next_sample] < t_new;
        let mut f_new_valid = false;
        if wants_samples {
            match &tab.dense {
                DenseOutput::Stages { rows, h: coef } => {
                    for (l, q) in w.q.iter_mut().enumerate().take(*rows) {
                        let q = q.as_mut();
                        q.fill(0.0);
                        for (j, uj) in w.u.iter().enumerate().take(tab.stages) {
                            let c = coef[l][j];
                            if c != 0.0 {
                                let uj = uj.as_ref();
                                for k in 0..n {
                                    q[k] += c * uj[k];
                                }
                            }
                        }
                    }
                    for q in w.q.iter_mut().skip(*rows) {
                        q.as_mut().fill(0.0);
                    }
                }
                DenseOutput::Hermite => {
                    // f(t_new, y_new) is the next step's first stage, so this costs
                    // nothing extra unless the solve ends here.
                    self.system.rhs(t_new, w.y_new.as_ref(), w.f_stage.as_mut());
                    self.stats.rhs_evals += 1;
                    f_new_valid = true;
                    let (f0, f1) = (w.f0.as_ref(), w.f_stage.as_ref());
                    let yn = w.y_new.as_ref();
                    let [q0, q1, q2] = &mut w.q;
                    let (q0, q1) = (q0.as_mut(), q1.as_mut());
                    for k in 0..n {
                        let delta = yn[k] - y[k];
                        q0[k] = h * f0[k] - delta;
                        q1[k] = 2.0 * delta - h * f0[k] - h * f1[k];
                    }
                    q2.as_mut().fill(0.0);
                }
            }
            while self.next_sample < self.samples.len() && self.samples[self.next_sample] < t_new {
                let ts = self.samples[self.next_sample];
                let th = (ts - t) / h;
                let th1 = 1.0 - th;
                let out = w.scratch.as_mut();
                let (yn, q0, q1, q2) = (
                    w.y_new.as_ref(),
                    w.q[0].as_ref(),
                    w.q[1].as_ref(),
                    w.q[2].as_ref(),
                );
                for k in 0..n {
                    out[k] = th1 * y[k] + th * (yn[k] + th1 * (q0[k] + th * (q1[k] + th * q2[k])));
                }
                (self.observer)(ts, w.scratch.as_ref());
                self.next_sample += 1;
            }
        }
        y.copy_from_slice(w.y_new.as_ref());
        // The f value at the new state, if some stage already computed it.
        if f_new_valid || have_fsal {
            std::mem::swap(&mut w.f0, &mut w.f_stage);
            w.f0_valid = true;
        } else {
            w.f0_valid = false;
        }
        w.jac_valid = false;
    }

    /// Fixed steps over [t, end].
    fn fixed_piece<B: Backend>(
        &mut self,
        w: &mut Work<B>,
        t: &mut f64,
        y: &mut [f64],
        end: f64,
        h_max: f64,
    ) -> Result<(), IntegrationError> {
        let start = *t;
        let len = end - start;
        // Rounding guard: a length of exactly k·h must give k steps, not k + 1.
        let steps = ((len / h_max) * (1.0 - 4.0 * f64::EPSILON)).ceil().max(1.0) as usize;
        for k in 0..steps {
            if self.stats.steps() >= self.solver.options.max_steps {
                let max_steps = self.solver.options.max_steps;
                return Err(self.fail(*t, ErrorKind::TooManySteps { max_steps }));
            }
            // Step ends computed from the piece start, so rounding does not accumulate.
            let t_new = if k + 1 == steps {
                end
            } else {
                start + len * (k + 1) as f64 / steps as f64
            };
            let h = t_new - *t;
            self.prepare(w, *t, y)?;
            match self.attempt(w, *t, y, h, self.solver.fixed_stages) {
                Ok(()) => {}
                Err(StepFailure::Singular) => {
                    self.stats.rejected += 1;
                    return Err(self.fail(*t, ErrorKind::SingularMatrix { h }));
                }
                Err(StepFailure::NonFinite) => {
                    self.stats.rejected += 1;
                    return Err(self.fail(*t, ErrorKind::NonFiniteState { what: "state" }));
                }
            }
            self.stats.record_step(h, false);
            self.accept(w, *t, y, h, t_new, self.solver.fixed_stages);
            *t = t_new;
        }
        Ok(())
    }

    /// Hairer's starting step (Hairer, Nørsett & Wanner, *Solving ODEs I*, II.4): a step
    /// whose explicit Euler error estimate is about 1 % of the tolerance, capped at 100×
    /// the step with |h f| ≈ 1 % of |y|. One f evaluation.
    fn initial_step<B: Backend>(&mut self, w: &mut Work<B>, t: f64, y: &[f64], end: f64) -> f64 {
        let o = &self.solver.options;
        let cap = o.h_max.min(end - t);
        if let Some(h0) = o.h0 {
            return h0.min(cap);
        }
        let n = y.len();
        let zeros = w.scratch.as_mut();
        zeros.fill(0.0);
        let d0 = weighted_rms(o, y, y, w.scratch.as_ref());
        let d1 = weighted_rms(o, w.f0.as_ref(), y, w.scratch.as_ref());
        // A tolerance far below a component's f can make d1 overflow and h0 vanish;
        // fall back to a millionth of the piece then.
        let fallback = 1e-6 * cap;
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(cap);
        let h0 = if h0 > 0.0 { h0 } else { fallback };
        let ys = w.y_stage.as_mut();
        let f0 = w.f0.as_ref();
        for k in 0..n {
            ys[k] = y[k] + h0 * f0[k];
        }
        self.system
            .rhs(t + h0, w.y_stage.as_ref(), w.f_stage.as_mut());
        self.stats.rhs_evals += 1;
        let diff = w.scratch.as_mut();
        let (f0, f1) = (w.f0.as_ref(), w.f_stage.as_ref());
        for k in 0..n {
            diff[k] = f1[k] - f0[k];
        }
        let d2 = weighted_rms(o, w.scratch.as_ref(), y, y) / h0;
        if !d2.is_finite() {
            return h0;
        }
        let dm = d1.max(d2);
        let p = f64::from(self.solver.tableau.order);
        let h1 = if dm <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dm).powf(1.0 / (p + 1.0))
        };
        let h = (100.0 * h0).min(h1).min(cap);
        if h > 0.0 {
            h
        } else {
            fallback
        }
    }

    /// Error-controlled steps over [t, end], landing exactly on `end`.
    fn adaptive_piece<B: Backend>(
        &mut self,
        w: &mut Work<B>,
        t: &mut f64,
        y: &mut [f64],
        end: f64,
    ) -> Result<(), IntegrationError> {
        let o = &self.solver.options;
        let (h_max, h_min, max_steps) = (o.h_max, o.h_min, o.max_steps);
        let expo = self.solver.tableau.error_exponent();
        let stages = self.solver.tableau.stages;
        self.prepare(w, *t, y)?;
        let mut h = self.initial_step(w, *t, y, end);
        let mut ctl = Controller {
            accepted: 0,
            h_acc: h,
            err_acc: 1.0,
            rejected: false,
        };
        let mut singular_in_a_row = 0;
        let mut rejected_in_a_row = 0;
        let mut last_failure_non_finite = false;
        loop {
            if self.stats.steps() >= max_steps {
                return Err(self.fail(*t, ErrorKind::TooManySteps { max_steps }));
            }
            // Land exactly on the end of the piece (rodas.f's rule: stretch by up to
            // 0.01 % rather than leave a sliver).
            let last = *t + 1.0001 * h >= end;
            if last {
                h = end - *t;
            }
            // Shorter steps than 16 roundoff units of t cannot move t. Near t = 0 that
            // floor vanishes, so also give up after MAX_REJECTIONS rejections in a
            // row (h cut by at least 5^40 ≈ 1e28): an error estimate that does not
            // shrink with h is roundoff, not truncation error.
            let h_floor = h_min.max(16.0 * f64::EPSILON * t.abs());
            if (h < h_floor || rejected_in_a_row > MAX_REJECTIONS) && !last {
                let kind = if last_failure_non_finite {
                    ErrorKind::NonFiniteState { what: "state" }
                } else {
                    ErrorKind::StepSizeTooSmall { h }
                };
                return Err(self.fail(*t, kind));
            }
            self.prepare(w, *t, y)?;
            last_failure_non_finite = false;
            let err = match self.attempt(w, *t, y, h, stages) {
                Ok(()) => {
                    singular_in_a_row = 0;
                    self.error_norm(w, y)
                }
                Err(StepFailure::Singular) => {
                    // rodas.f: halve the step, give up after 5 singular matrices in a row.
                    self.stats.rejected += 1;
                    singular_in_a_row += 1;
                    if singular_in_a_row > 5 {
                        return Err(self.fail(*t, ErrorKind::SingularMatrix { h }));
                    }
                    h *= 0.5;
                    ctl.rejected = true;
                    continue;
                }
                Err(StepFailure::NonFinite) => {
                    last_failure_non_finite = true;
                    f64::INFINITY
                }
            };
            let previous = (ctl.accepted > 0).then_some((ctl.h_acc, ctl.err_acc));
            let fac = step_factor(o, expo, err, h, previous);
            if err <= 1.0 {
                ctl.h_acc = h;
                ctl.err_acc = err.max(1e-2);
                ctl.accepted += 1;
                rejected_in_a_row = 0;
                let t_new = if last { end } else { *t + h };
                self.stats.record_step(h, last);
                self.accept(w, *t, y, h, t_new, stages);
                *t = t_new;
                if last {
                    return Ok(());
                }
                let mut h_new = (h / fac).min(h_max);
                if ctl.rejected {
                    h_new = h_new.min(h);
                }
                ctl.rejected = false;
                h = h_new;
            } else {
                self.stats.rejected += 1;
                rejected_in_a_row += 1;
                ctl.rejected = true;
                h /= fac;
            }
        }
    }
}
