//! The step control of one solve, as a state machine: validation, pieces between
//! breakpoints, the starting step, Gustafsson's controller, rejections, fixed steps,
//! samples and failures. It is *the* control flow of every solve: the single-solve
//! driver ([`crate::Rosenbrock::integrate_with`]) runs one machine and serves each of its
//! requests at once; the lane driver ([`crate::Rosenbrock::integrate_lanes`]) runs one
//! machine per lane and serves each kind of request for all lanes waiting for it in one
//! lane-wide call.
//!
//! The machine holds the scalar state of a solve (step size, controller, counters,
//! piece, sample cursor, [`Stats`]) and no vectors: it reads what it needs of them
//! through [`Vectors`], implemented by each driver for "lane `l`" of its storage. It runs
//! until it needs an evaluation, records what it waits for in [`Control::wait`], and is
//! resumed with [`Control::resume`] once the driver has served that.

use crate::error::{ErrorKind, IntegrationError};
use crate::options::Stats;
use crate::options::{Options, RestartStep};
use crate::solver::Rosenbrock;
use crate::step;
use crate::tableau::DenseOutput;

/// Consecutive rejected steps after which the step size is declared too small.
const MAX_REJECTIONS: usize = 40;

/// fac = h / h_new after an attempt of size `h` with error norm `err`: from the error
/// alone, bounded so that h_new ∈ [fac_min h, fac_max h]; for an accepted step with a
/// `previous` accepted one (its h and error), Gustafsson's predictive controller (HW II,
/// IV.8, eq. (8.21)), as in rodas.f: also the error trend of the last two accepted
/// steps, taking the more cautious proposal. `expo` = the tableau's error exponent.
pub(crate) fn step_factor(
    o: &Options,
    expo: f64,
    err: f64,
    h: f64,
    previous: Option<(f64, f64)>,
) -> f64 {
    let bound = |f: f64| f.clamp(1.0 / o.fac_max, 1.0 / o.fac_min);
    let mut fac = bound(step::pow(err, expo) / o.safety);
    if err <= 1.0 {
        if let Some((h_acc, err_acc)) = previous {
            let gus = (h_acc / h) * step::pow(err * err / err_acc, expo) / o.safety;
            fac = fac.max(bound(gus));
        }
    }
    fac
}

/// What a solve waits for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Wait {
    /// No task (finished, or never loaded).
    Idle,
    /// J and ∂f/∂t at (t, y), and f(t, y) too when `f`.
    Derivatives { f: bool },
    /// The starting-step probe f(t + h₀, y + h₀ f₀).
    Probe,
    /// f(t + h, y_new) for Hermite dense output.
    Hermite,
    /// Factorise `I/(hγ) − J` with [`Control::h`] and run the stages.
    Attempt,
}

/// How an attempt ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Outcome {
    /// Finite `y_new`, with this error norm.
    Ok(f64),
    /// `W` could not be factorised.
    Singular,
    /// `y_new` is not finite.
    NonFinite,
}

/// Where f at the new state comes from after an accepted step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum NewF {
    /// Not known: evaluated at the next step.
    Unknown,
    /// The last stage's f (FSAL).
    LastStage,
    /// The Hermite evaluation.
    Hermite,
}

/// What the step control needs of the vectors of a solve, lane `l` of a driver's
/// storage (always 0 for the single-solve driver).
pub(crate) trait Vectors {
    /// The system's dimension.
    fn dim(&self) -> usize;
    /// Loads the next task into lane `l`: the state becomes its y₀; returns its
    /// (t₀, t_end), or `None` when no task is left.
    fn load(&mut self, l: usize) -> Option<(f64, f64)>;
    /// Time of the current state.
    fn t(&self, l: usize) -> f64;
    fn set_t(&mut self, l: usize, t: f64);
    /// Sample times (ascending) of the task.
    fn samples(&self, l: usize) -> &[f64];
    /// Breakpoints (ascending) of the task, looked up afresh at every piece.
    fn breakpoints(&self, l: usize) -> &[f64];
    /// `System::enter_piece` on the current state.
    fn enter_piece(&mut self, l: usize, t: f64);
    /// The current state is finite.
    fn state_finite(&self, l: usize) -> bool;
    /// After a derivatives request: f₀, J and ∂f/∂t are finite.
    fn f0_finite(&self, l: usize) -> bool;
    fn jacobian_finite(&self, l: usize) -> bool;
    fn time_derivative_finite(&self, l: usize) -> bool;
    /// First half of the starting step: (h₀, d₁) from y and f₀ (see `step::starting_probe`).
    fn starting_probe(&self, l: usize, cap: f64) -> (f64, f64);
    /// After the probe: its weighted difference quotient d₂.
    fn probe_norm(&mut self, l: usize, h0: f64) -> f64;
    /// After an attempt.
    fn outcome(&self, l: usize) -> Outcome;
    /// Feeds the observer every sample from index `next` on that lies before `t_new`,
    /// from the dense output of the accepted step (t, h) (stage form, or Hermite with
    /// the f of the Hermite request); returns the next index.
    fn emit_samples(&mut self, l: usize, t: f64, h: f64, t_new: f64, next: usize) -> usize;
    /// The state moves to y_new; f₀ becomes `new_f`'s value.
    fn advance(&mut self, l: usize, new_f: NewF);
    /// Feeds the observer the samples from index `next` at `t_end` (the final state).
    fn emit_final(&mut self, l: usize, t_end: f64, next: usize) -> usize;
    /// The task ended: the final state, or on error the last accepted one.
    fn finish(&mut self, l: usize, result: Result<Stats, IntegrationError>);
}

/// Where `prepare` continues once f₀, J and ∂f/∂t are valid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum After {
    /// The starting step of an adaptive piece.
    Initial,
    /// A step attempt.
    Attempt,
}

/// The next thing the control flow does.
enum Go {
    Load,
    PieceLoop,
    PieceDone,
    StepTop,
    Prepare,
    AfterAccept,
    Blocked,
}

/// The control state of one solve.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Control {
    /// What the solve waits for.
    pub wait: Wait,
    /// The system does not depend on t: ∂f/∂t is neither evaluated nor counted.
    autonomous: bool,
    after: After,
    /// `load` returned `None`: never ask again.
    exhausted: bool,
    t_end: f64,
    /// End of the current piece.
    end: f64,
    pub stats: Stats,
    next_sample: usize,
    f0_valid: bool,
    jac_valid: bool,
    /// Step size of the next or current attempt.
    pub h: f64,
    /// The current attempt lands on the end of the piece.
    last: bool,
    /// Gustafsson's controller: accepted steps in this piece, the last accepted step
    /// and its error, and whether the last attempt was rejected.
    ctl_accepted: usize,
    h_acc: f64,
    err_acc: f64,
    ctl_rejected: bool,
    singular_in_a_row: usize,
    rejected_in_a_row: usize,
    last_failure_non_finite: bool,
    /// h / h_new of the accepted step, applied once its accept completes.
    fac: f64,
    /// Starting step, between its two halves.
    pub h0: f64,
    d1: f64,
    cap: f64,
    /// Fixed-step piece: start, length, step count, steps done.
    piece_start: f64,
    piece_len: f64,
    piece_steps: usize,
    piece_k: usize,
    /// End time of the attempt being accepted.
    pub t_new: f64,
    /// The step the controller planned for the current attempt, before it was clipped
    /// to land on the end of the piece ([`crate::RestartStep::Carry`]).
    h_planned: f64,
}

impl Control {
    /// The control of a solve of a system that is `autonomous` or not, before its task
    /// is loaded.
    pub fn new(autonomous: bool) -> Self {
        Control {
            wait: Wait::Idle,
            autonomous,
            after: After::Attempt,
            exhausted: false,
            t_end: 0.0,
            end: 0.0,
            stats: Stats::default(),
            next_sample: 0,
            f0_valid: false,
            jac_valid: false,
            h: 0.0,
            last: false,
            ctl_accepted: 0,
            h_acc: 0.0,
            err_acc: 1.0,
            ctl_rejected: false,
            singular_in_a_row: 0,
            rejected_in_a_row: 0,
            last_failure_non_finite: false,
            fac: 1.0,
            h0: 0.0,
            d1: 0.0,
            cap: 0.0,
            piece_start: 0.0,
            piece_len: 0.0,
            piece_steps: 0,
            piece_k: 0,
            t_new: 0.0,
            h_planned: 0.0,
        }
    }

    /// Loads the first task of lane `l` and runs until it waits.
    pub fn start<V: Vectors + ?Sized>(&mut self, solver: &Rosenbrock, l: usize, v: &mut V) {
        self.run(solver, l, v, Go::Load);
    }

    /// Continues after the driver served [`Control::wait`].
    pub fn resume<V: Vectors + ?Sized>(&mut self, solver: &Rosenbrock, l: usize, v: &mut V) {
        let go = match self.wait {
            Wait::Idle => return,
            Wait::Derivatives { f } => self.on_derivatives(l, v, f),
            Wait::Probe => self.on_probe(solver, l, v),
            Wait::Hermite => {
                self.stats.rhs_evals += 1;
                let t = v.t(l);
                self.next_sample = v.emit_samples(l, t, self.h, self.t_new, self.next_sample);
                self.finish_accept(l, v, NewF::Hermite)
            }
            Wait::Attempt => self.on_attempt(solver, l, v),
        };
        self.run(solver, l, v, go);
    }

    /// The tasks's statistics count the work of a request served to it: f evaluations
    /// of an attempt's stages and its linear solves.
    pub fn count_attempt(&mut self, rhs_evals: usize, linear_solves: usize) {
        self.stats.rhs_evals += rhs_evals;
        self.stats.linear_solves += linear_solves;
    }

    fn run<V: Vectors + ?Sized>(&mut self, solver: &Rosenbrock, l: usize, v: &mut V, mut go: Go) {
        loop {
            go = match go {
                Go::Load => self.load(solver, l, v),
                Go::PieceLoop => self.piece_loop(solver, l, v),
                Go::PieceDone => self.piece_done(l, v),
                Go::StepTop => self.step_top(solver, l, v),
                Go::Prepare => self.prepare(solver, l, v),
                Go::AfterAccept => self.after_accept(solver, l, v),
                Go::Blocked => return,
            }
        }
    }

    fn block(&mut self, wait: Wait) -> Go {
        self.wait = wait;
        Go::Blocked
    }

    /// Ends the task with an error; the state is the last accepted one.
    fn fail<V: Vectors + ?Sized>(&mut self, l: usize, v: &mut V, kind: ErrorKind) -> Go {
        let err = IntegrationError {
            kind,
            t: v.t(l),
            stats: self.stats,
        };
        v.finish(l, Err(err));
        Go::Load
    }

    /// Loads the next task and validates it.
    fn load<V: Vectors + ?Sized>(&mut self, solver: &Rosenbrock, l: usize, v: &mut V) -> Go {
        self.wait = Wait::Idle;
        if self.exhausted {
            return Go::Blocked;
        }
        let Some((t0, t_end)) = v.load(l) else {
            self.exhausted = true;
            return Go::Blocked;
        };
        v.set_t(l, t0);
        if let Err(reason) = solver.validate(v.dim(), t0, t_end, v.samples(l)) {
            let err = IntegrationError {
                kind: ErrorKind::InvalidInput { reason },
                t: t0,
                stats: Stats::default(),
            };
            v.finish(l, Err(err));
            return Go::Load;
        }
        *self = Control {
            t_end,
            next_sample: v.samples(l).partition_point(|&s| s < t0),
            ..Control::new(self.autonomous)
        };
        v.enter_piece(l, t0);
        Go::PieceLoop
    }

    /// The top of the piece loop: the piece ends at the first breakpoint after t, or at
    /// t_end (breakpoints are looked up afresh because `enter_piece` may change them).
    fn piece_loop<V: Vectors + ?Sized>(&mut self, solver: &Rosenbrock, l: usize, v: &mut V) -> Go {
        if !v.state_finite(l) {
            return self.fail(l, v, ErrorKind::NonFiniteState { what: "state" });
        }
        let t = v.t(l);
        let t_end = self.t_end;
        let end = v
            .breakpoints(l)
            .iter()
            .copied()
            .find(|&b| b > t && b < t_end)
            .unwrap_or(t_end);
        self.end = end;
        self.f0_valid = false;
        self.jac_valid = false;
        if end <= t {
            return Go::PieceDone;
        }
        match solver.options.fixed_step {
            Some(h_max) => {
                // Rounding guard: a length of exactly k·h must give k steps, not k + 1.
                let len = end - t;
                self.piece_start = t;
                self.piece_len = len;
                self.piece_steps =
                    ((len / h_max) * (1.0 - 4.0 * f64::EPSILON)).ceil().max(1.0) as usize;
                self.piece_k = 0;
                Go::StepTop
            }
            None => {
                self.after = After::Initial;
                Go::Prepare
            }
        }
    }

    /// The end of a piece: the next piece, or the end of the solve.
    fn piece_done<V: Vectors + ?Sized>(&mut self, l: usize, v: &mut V) -> Go {
        let end = self.end;
        v.set_t(l, end);
        if end >= self.t_end {
            // Samples at t_end itself: the final state.
            self.next_sample = v.emit_final(l, self.t_end, self.next_sample);
            v.finish(l, Ok(self.stats));
            return Go::Load;
        }
        v.enter_piece(l, end);
        Go::PieceLoop
    }

    /// Makes f₀, J and ∂f/∂t valid, then continues.
    fn prepare<V: Vectors + ?Sized>(&mut self, solver: &Rosenbrock, l: usize, v: &mut V) -> Go {
        if !self.f0_valid || !self.jac_valid {
            return self.block(Wait::Derivatives { f: !self.f0_valid });
        }
        match self.after {
            After::Initial => self.initial_step(solver, l, v),
            After::Attempt => {
                self.last_failure_non_finite = false;
                self.block(Wait::Attempt)
            }
        }
    }

    /// f₀ (if asked for), J and ∂f/∂t arrived: counted and checked in that order (J is
    /// not looked at after a non-finite f₀).
    fn on_derivatives<V: Vectors + ?Sized>(&mut self, l: usize, v: &mut V, f: bool) -> Go {
        if f {
            self.stats.rhs_evals += 1;
            if !v.f0_finite(l) {
                return self.fail(l, v, ErrorKind::NonFiniteState { what: "f(t, y)" });
            }
            self.f0_valid = true;
        }
        self.stats.jacobian_evals += 1;
        if !v.jacobian_finite(l) {
            return self.fail(l, v, ErrorKind::NonFiniteState { what: "Jacobian" });
        }
        if !self.autonomous {
            self.stats.time_derivative_evals += 1;
            if !v.time_derivative_finite(l) {
                return self.fail(l, v, ErrorKind::NonFiniteState { what: "df/dt" });
            }
        }
        self.jac_valid = true;
        Go::Prepare
    }

    /// First half of the starting step, up to the probe evaluation.
    fn initial_step<V: Vectors + ?Sized>(
        &mut self,
        solver: &Rosenbrock,
        l: usize,
        v: &mut V,
    ) -> Go {
        let o = &solver.options;
        let cap = o.h_max.min(self.end - v.t(l));
        if let Some(h0) = o.h0 {
            self.h = h0.min(cap);
            return self.start_controller();
        }
        // h_planned is 0 in the first piece (a fresh Control), so t0 always probes.
        if o.restart_step == RestartStep::Carry && self.h_planned > 0.0 {
            self.h = self.h_planned.min(cap);
            return self.start_controller();
        }
        let (h0, d1) = v.starting_probe(l, cap);
        self.h0 = h0;
        self.d1 = d1;
        self.cap = cap;
        self.block(Wait::Probe)
    }

    /// Second half of the starting step, with the probe's f served.
    fn on_probe<V: Vectors + ?Sized>(&mut self, solver: &Rosenbrock, l: usize, v: &mut V) -> Go {
        self.stats.rhs_evals += 1;
        let d2 = v.probe_norm(l, self.h0);
        self.h = step::starting_step(self.h0, self.d1, d2, self.cap, solver.tableau.order);
        self.start_controller()
    }

    /// The controller's state at the start of an adaptive piece.
    fn start_controller(&mut self) -> Go {
        self.ctl_accepted = 0;
        self.h_acc = self.h;
        self.err_acc = 1.0;
        self.ctl_rejected = false;
        self.singular_in_a_row = 0;
        self.rejected_in_a_row = 0;
        self.last_failure_non_finite = false;
        Go::StepTop
    }

    /// The top of the step loop of an adaptive or a fixed-step piece.
    fn step_top<V: Vectors + ?Sized>(&mut self, solver: &Rosenbrock, l: usize, v: &mut V) -> Go {
        let o = &solver.options;
        let max_steps = o.max_steps;
        let t = v.t(l);
        if o.fixed_step.is_some() {
            let k = self.piece_k;
            if k == self.piece_steps {
                return Go::PieceDone;
            }
            if self.stats.steps() >= max_steps {
                return self.fail(l, v, ErrorKind::TooManySteps { max_steps });
            }
            // Step ends computed from the piece start, so rounding does not accumulate.
            self.t_new = if k + 1 == self.piece_steps {
                self.end
            } else {
                self.piece_start + self.piece_len * (k + 1) as f64 / self.piece_steps as f64
            };
            self.h = self.t_new - t;
            self.after = After::Attempt;
            return Go::Prepare;
        }
        if self.stats.steps() >= max_steps {
            return self.fail(l, v, ErrorKind::TooManySteps { max_steps });
        }
        // Land exactly on the end of the piece (rodas.f's rule: stretch by up to 0.01 %
        // rather than leave a sliver).
        let end = self.end;
        self.h_planned = self.h;
        self.last = t + 1.0001 * self.h >= end;
        if self.last {
            self.h = end - t;
        }
        // Shorter steps than 16 roundoff units of t cannot move t. Near t = 0 that floor
        // vanishes, so also give up after MAX_REJECTIONS rejections in a row (h cut by at
        // least 5^40 ≈ 1e28): an error estimate that does not shrink with h is roundoff,
        // not truncation error.
        let h_floor = o.h_min.max(16.0 * f64::EPSILON * t.abs());
        if (self.h < h_floor || self.rejected_in_a_row > MAX_REJECTIONS) && !self.last {
            let kind = if self.last_failure_non_finite {
                ErrorKind::NonFiniteState { what: "state" }
            } else {
                ErrorKind::StepSizeTooSmall { h: self.h }
            };
            return self.fail(l, v, kind);
        }
        self.after = After::Attempt;
        Go::Prepare
    }

    /// The step loop after an attempt: accept, or reject and shrink h.
    fn on_attempt<V: Vectors + ?Sized>(&mut self, solver: &Rosenbrock, l: usize, v: &mut V) -> Go {
        let o = &solver.options;
        let t = v.t(l);
        let h = self.h;
        let outcome = v.outcome(l);
        if o.fixed_step.is_some() {
            return match outcome {
                Outcome::Singular => {
                    self.stats.rejected += 1;
                    self.fail(l, v, ErrorKind::SingularMatrix { h })
                }
                Outcome::NonFinite => {
                    self.stats.rejected += 1;
                    self.fail(l, v, ErrorKind::NonFiniteState { what: "state" })
                }
                Outcome::Ok(_) => {
                    self.stats.record_step(h, false);
                    self.accept(solver, l, v, t)
                }
            };
        }
        let err = match outcome {
            Outcome::Ok(err) => {
                self.singular_in_a_row = 0;
                err
            }
            Outcome::Singular => {
                // rodas.f: halve the step, give up after 5 singular matrices in a row.
                self.stats.rejected += 1;
                self.singular_in_a_row += 1;
                if self.singular_in_a_row > 5 {
                    return self.fail(l, v, ErrorKind::SingularMatrix { h });
                }
                self.h *= 0.5;
                self.ctl_rejected = true;
                return Go::StepTop;
            }
            Outcome::NonFinite => {
                self.last_failure_non_finite = true;
                f64::INFINITY
            }
        };
        let previous = (self.ctl_accepted > 0).then_some((self.h_acc, self.err_acc));
        let fac = step_factor(o, solver.tableau.error_exponent(), err, h, previous);
        if err <= 1.0 {
            self.h_acc = h;
            self.err_acc = err.max(1e-2);
            self.ctl_accepted += 1;
            self.rejected_in_a_row = 0;
            self.t_new = if self.last { self.end } else { t + h };
            self.fac = fac;
            self.stats.record_step(h, self.last);
            self.accept(solver, l, v, t)
        } else {
            self.stats.rejected += 1;
            self.rejected_in_a_row += 1;
            self.ctl_rejected = true;
            self.h /= fac;
            Go::StepTop
        }
    }

    /// An accepted step from t to `t_new`: dense output at the samples it covers (after
    /// the Hermite evaluation for a method without stage-form output), then the move.
    fn accept<V: Vectors + ?Sized>(
        &mut self,
        solver: &Rosenbrock,
        l: usize,
        v: &mut V,
        t: f64,
    ) -> Go {
        self.stats.accepted += 1;
        let samples = v.samples(l);
        let i = self.next_sample;
        let wants_samples = i < samples.len() && samples[i] < self.t_new;
        let new_f = if solver.tableau.fsal && solver.stages_per_attempt() == solver.tableau.stages {
            NewF::LastStage
        } else {
            NewF::Unknown
        };
        if !wants_samples {
            return self.finish_accept(l, v, new_f);
        }
        match solver.tableau.dense {
            DenseOutput::Stages { .. } => {
                self.next_sample = v.emit_samples(l, t, self.h, self.t_new, i);
                self.finish_accept(l, v, new_f)
            }
            // f(t_new, y_new) is the next step's first stage, so this costs nothing
            // extra unless the solve ends here.
            DenseOutput::Hermite => self.block(Wait::Hermite),
        }
    }

    /// The move to the accepted state.
    fn finish_accept<V: Vectors + ?Sized>(&mut self, l: usize, v: &mut V, new_f: NewF) -> Go {
        v.advance(l, new_f);
        self.f0_valid = new_f != NewF::Unknown;
        self.jac_valid = false;
        Go::AfterAccept
    }

    /// After an accepted step: the next step size, or the end of the piece.
    fn after_accept<V: Vectors + ?Sized>(
        &mut self,
        solver: &Rosenbrock,
        l: usize,
        v: &mut V,
    ) -> Go {
        v.set_t(l, self.t_new);
        if solver.options.fixed_step.is_some() {
            self.piece_k += 1;
            return Go::StepTop;
        }
        if self.last {
            return Go::PieceDone;
        }
        let h = self.h;
        let mut h_new = (h / self.fac).min(solver.options.h_max);
        if self.ctl_rejected {
            h_new = h_new.min(h);
        }
        self.ctl_rejected = false;
        self.h = h_new;
        Go::StepTop
    }
}
