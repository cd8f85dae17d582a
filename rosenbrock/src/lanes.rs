//! Lane-parallel integration: `L` independent solves ("tasks") advanced together, so that
//! one call of a right-hand side written over [`lanes::Real`] evaluates all of them.
//!
//! The application integrates thousands of short, independent stiff problems. One of
//! them alone is latency-bound (a few hundred flops per f evaluation, a dozen per linear
//! solve), but a model whose f, J and ∂f/∂t are written over `lanes::F64s<L>` evaluates
//! `L` states for about the cost of one or two. [`Rosenbrock::integrate_lanes`] runs the
//! step control of `control.rs` once per lane, each lane with its own step size,
//! pieces and samples, and serves each kind of request (derivatives, starting-step
//! probes and Hermite evaluations, attempts) for every lane waiting for it in one
//! lane-wide call: the lowest-numbered kind some lane waits for first (evaluations, then
//! derivatives, then attempts), so every active lane takes part in nearly every attempt.
//!
//! # Storage
//!
//! A state is `[F64s<L>; N]`: `y[k][l]` is component `k` of lane `l`; the Jacobian is
//! column-major, `jac[j][i][l]` = ∂f_i/∂y_j of lane `l`. Stage assembly, the structured
//! W solve ([`MechanicalBlocks`]), the error norm and the dense-output coefficients are
//! the code of the single solve (`step.rs`, written over the number type), run on
//! these arrays; what is per lane runs per lane on `f64`: the control decisions, the
//! `Q × Q` pivoting LU, the dense LU of a lane whose structure fails, and the dense output
//! at the lane's own sample times.
//!
//! Lanes that take no part in a call (idle lanes, lanes waiting for another kind of
//! request) get a copy of a participant's `t` and `y` as input, and their output is
//! discarded, so no lane computes on garbage.
//!
//! A lane whose task ends (success or error) reports it ([`LaneSystem::finish`]) and asks
//! for the next one ([`LaneSystem::load`]) at once, so all lanes stay busy until the supply
//! runs out; a lane for which `load` returned `None` is not asked again.
//!
//! # Bitwise equality with one solve
//!
//! Given a lane system whose f, J and ∂f/∂t are, lane by lane, bitwise those of a
//! [`crate::System`], every task's samples, final state, error and [`Stats`] are bitwise
//! those of `integrate_with::<MechanicalBlocks<N, Q>, _, _>` on that system: both run the
//! same step control, and the vector arithmetic is the same code instantiated at `f64`
//! and at `F64s<L>`, whose every lane rounds as `f64` does. No lane reads another lane's
//! data: a result does not depend on `L`, on the other tasks, or on the order of loading.
//! The lane system must be deterministic and lane-separable (lane `l`'s outputs may
//! depend only on `t[l]`, `y[·][l]` and the task and piece of lane `l`), which a model
//! written over [`lanes::Real`] is by construction.
//!
//! # Cost
//!
//! `cargo bench -p rosenbrock --bench lanes` measures the driver's own time per
//! task-step on a 12-state test problem (see PERFORMANCE.md).

use ::lanes::{F64s, Isa, Kernel, Mask, Real};
use nalgebra::{Const, DimMin};

use crate::control::{Control, NewF, Outcome, Vectors, Wait};
use crate::error::IntegrationError;
use crate::linalg::MechanicalBlocks;
use crate::options::Stats;
use crate::solver::Rosenbrock;
use crate::step;
use crate::tableau::{DenseOutput, MAX_STAGES};

/// One solve ("task") to run in a lane: integrate from `t0` to `t_end` starting at
/// `y0`, as [`Rosenbrock::integrate_with`] would with these arguments.
#[derive(Clone, Debug, PartialEq)]
pub struct LaneTask<const N: usize> {
    /// Start time (units of t).
    pub t0: f64,
    /// End time, `t_end ≥ t0`.
    pub t_end: f64,
    /// Initial state.
    pub y0: [f64; N],
}

/// An ODE system of dimension `N` evaluated for `L` lanes at once, plus the supply of
/// tasks and the sinks of their results.
///
/// `y[k][l]` is state `k` of lane `l`. Lanes that take no part in a call hold a copy of
/// some participating lane's `t` and `y`; their results are ignored. Lane `l`'s outputs
/// must depend only on `t[l]`, `y[·][l]` and the task (and piece) of lane `l`.
pub trait LaneSystem<const N: usize, const L: usize> {
    /// `dy[k][l] = f_k(t[l], y[·][l])` for every lane.
    fn rhs(&self, t: F64s<L>, y: &[F64s<L>; N], dy: &mut [F64s<L>; N]);

    /// `jac[j][i][l] = ∂f_i/∂y_j` at `(t[l], y[·][l])`; arrives zeroed, so a sparse
    /// Jacobian need only write its non-zeros.
    fn jacobian(&self, t: F64s<L>, y: &[F64s<L>; N], jac: &mut [[F64s<L>; N]; N]);

    /// `dfdt[k][l] = ∂f_k/∂t` at `(t[l], y[·][l])` (exact; there is no finite-difference
    /// default). Arrives zeroed. Never called when [`LaneSystem::is_autonomous`].
    fn time_derivative(&self, t: F64s<L>, y: &[F64s<L>; N], dfdt: &mut [F64s<L>; N]);

    /// `jacobian` and, unless [`LaneSystem::is_autonomous`], `time_derivative` at one
    /// point, as [`crate::System::jacobian_and_time_derivative`]: a system whose two share
    /// work overrides it; the values must be those of the two calls, bit for bit.
    fn jacobian_and_time_derivative(
        &self,
        t: F64s<L>,
        y: &[F64s<L>; N],
        jac: &mut [[F64s<L>; N]; N],
        dfdt: &mut [F64s<L>; N],
    ) {
        self.jacobian(t, y, jac);
        if !self.is_autonomous() {
            self.time_derivative(t, y, dfdt);
        }
    }

    /// True when f does not depend on t (as [`crate::System::is_autonomous`]).
    fn is_autonomous(&self) -> bool {
        false
    }

    /// As [`crate::System::fixed_sparsity`]: `jacobian` and `time_derivative` write the
    /// same entries at every call, so their storage is zeroed once, not per call.
    fn fixed_sparsity(&self) -> bool {
        false
    }

    /// Breakpoints (ascending) of the task currently in `lane`, as
    /// [`crate::System::breakpoints`]. Looked up afresh at the start of every piece.
    fn breakpoints(&self, _lane: usize) -> &[f64] {
        &[]
    }

    /// As [`crate::System::enter_piece`], for one lane: called at `t0` and on arrival
    /// at every breakpoint, before any evaluation of the new piece in that lane.
    fn enter_piece(&mut self, _lane: usize, _t: f64, _y: &mut [f64; N]) {}

    /// Loads the next task into `lane` (the system sets up that lane's parameters,
    /// schedule and sample times), or returns `None` when no task is left; `lane` is then
    /// not asked again.
    fn load(&mut self, lane: usize) -> Option<LaneTask<N>>;

    /// Sample times (ascending) of the task in `lane` (as `sample_times` of one solve).
    fn sample_times(&self, _lane: usize) -> &[f64] {
        &[]
    }

    /// The dense-output value at a sample time of the task in `lane` (as the observer of
    /// one solve gets it).
    fn observe(&mut self, _lane: usize, _t: f64, _y: &[f64; N]) {}

    /// The task in `lane` ended: `y` is the final state, or on error the last accepted
    /// state (at the error's `t`), exactly as a single solve leaves its `y`.
    fn finish(&mut self, lane: usize, y: &[f64; N], result: Result<Stats, IntegrationError>);
}

/// Work of the lane driver itself (one [`Rosenbrock::integrate_lanes`] call), for
/// judging how well the lanes were used. Per-task work is in each task's [`Stats`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LaneStats {
    /// Tasks loaded (including invalid ones).
    pub tasks: usize,
    /// Lane-wide calls of [`LaneSystem::rhs`] (stages, f at a step's start,
    /// starting-step probes, Hermite output).
    pub rhs_calls: usize,
    /// Lanes served an f value by those calls, summed: equals the sum of the tasks'
    /// `Stats::rhs_evals`. `rhs_lane_evals / (L · rhs_calls)` is the lane utilisation.
    pub rhs_lane_evals: usize,
    /// Lane-wide calls of [`LaneSystem::jacobian`].
    pub jacobian_calls: usize,
    /// Lane-wide calls of [`LaneSystem::time_derivative`].
    pub time_derivative_calls: usize,
    /// Attempt phases (lane-wide factorisation plus stages).
    pub attempts: usize,
    /// Lane factorisations that used the dense LU fallback (structure broken in the
    /// lane's Jacobian, or shift < 1), out of the tasks' `Stats::lu_factorizations`.
    pub dense_factorizations: usize,
}

type V<const N: usize, const L: usize> = [F64s<L>; N];

/// The vectors of the lanes.
struct Work<const N: usize, const Q: usize, const L: usize>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    t: F64s<L>,
    y: V<N, L>,
    f0: V<N, L>,
    ft: V<N, L>,
    u: [V<N, L>; MAX_STAGES],
    y_stage: V<N, L>,
    f_stage: V<N, L>,
    y_new: V<N, L>,
    err: V<N, L>,
    q: [V<N, L>; 3],
    /// The dense-output coefficients `q` of the last attempt are formed.
    q_fresh: bool,
    /// Inputs and output of evaluations that not every lane takes part in.
    t_eval: F64s<L>,
    y_eval: V<N, L>,
    f_eval: V<N, L>,
    jac_eval: [V<N, L>; N],
    ft_eval: V<N, L>,
    /// Per lane, from the last derivatives phase and the last attempt.
    f0_finite: [bool; L],
    jacobian_finite: [bool; L],
    time_derivative_finite: [bool; L],
    outcome: [Outcome; L],
    lin: MechanicalBlocks<N, Q, F64s<L>>,
}

/// The lanes' vectors and the system, as [`Vectors`] for the lanes' controls.
struct Lanes<'a, const N: usize, const Q: usize, const L: usize, S: ?Sized>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    solver: &'a Rosenbrock,
    system: &'a mut S,
    w: Box<Work<N, Q, L>>,
    atol: [f64; N],
    rtol: [f64; N],
    report: LaneStats,
}

fn lane_of<const N: usize, const L: usize>(v: &V<N, L>, l: usize) -> [f64; N] {
    std::array::from_fn(|k| v[k].lane(l))
}

fn set_lane<const N: usize, const L: usize>(v: &mut V<N, L>, l: usize, x: &[f64; N]) {
    for k in 0..N {
        v[k].set_lane(l, x[k]);
    }
}

/// `dst[k] = src[k]` in the lanes of `take`.
#[inline(always)]
fn select_lanes<const N: usize, const L: usize>(dst: &mut V<N, L>, src: &V<N, L>, take: Mask<L>) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = F64s::select(take, s, *d);
    }
}

/// Per lane: every component finite. Sums `x − x` (exactly +0 for a finite x, NaN for
/// ±∞ and NaN, and NaN stays NaN), so the scan is one add per component.
#[inline(always)]
fn finite_lanes<const L: usize>(v: &[F64s<L>]) -> [bool; L] {
    let mut acc = F64s::splat(0.0);
    for &x in v {
        #[allow(clippy::eq_op)]
        let d = x - x;
        acc += d;
    }
    acc.eq_lanes(F64s::splat(0.0)).to_array()
}

/// Copies lane `from` of `t` and `v` into every lane not in `part`.
#[inline(always)]
fn mirror<const L: usize>(t: &mut F64s<L>, v: &mut [F64s<L>], part: Mask<L>, from: usize) {
    let t0 = F64s::splat(t.lane(from));
    *t = F64s::select(part, *t, t0);
    for x in v.iter_mut() {
        let x0 = F64s::splat(x.lane(from));
        *x = F64s::select(part, *x, x0);
    }
}

impl<const N: usize, const Q: usize, const L: usize, S> Lanes<'_, N, Q, L, S>
where
    S: LaneSystem<N, L> + ?Sized,
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    /// f at each waiting lane's probe or Hermite point, in one lane-wide call.
    #[inline(always)]
    fn eval_phase(&mut self, controls: &[Control; L]) {
        let w = &mut *self.w;
        let mut part = [false; L];
        for (l, c) in controls.iter().enumerate() {
            match c.wait {
                Wait::Probe => {
                    let h0 = c.h0;
                    w.t_eval.set_lane(l, w.t.lane(l) + h0);
                    for k in 0..N {
                        w.y_eval[k].set_lane(l, w.y[k].lane(l) + h0 * w.f0[k].lane(l));
                    }
                }
                Wait::Hermite => {
                    w.t_eval.set_lane(l, c.t_new);
                    for k in 0..N {
                        w.y_eval[k].set_lane(l, w.y_new[k].lane(l));
                    }
                }
                _ => continue,
            }
            part[l] = true;
        }
        let first = part.iter().position(|&p| p).expect("a lane waits");
        let part_mask = Mask::from_array(part);
        mirror(&mut w.t_eval, &mut w.y_eval, part_mask, first);
        self.system.rhs(w.t_eval, &w.y_eval, &mut w.f_eval);
        self.report.rhs_calls += 1;
        self.report.rhs_lane_evals += part.iter().filter(|&&p| p).count();
    }

    /// J and ∂f/∂t at (t, y) for every waiting lane, and f for those that need it.
    #[inline(always)]
    fn derivatives_phase(&mut self, controls: &[Control; L]) {
        let w = &mut *self.w;
        let part = Mask::from_array(std::array::from_fn(|l| {
            matches!(controls[l].wait, Wait::Derivatives { .. })
        }));
        let with_f = Mask::from_array(std::array::from_fn(|l| {
            controls[l].wait == Wait::Derivatives { f: true }
        }));
        let autonomous = self.system.is_autonomous();
        let first = part
            .to_array()
            .iter()
            .position(|&p| p)
            .expect("a lane waits");
        // Every lane at its own point (the usual case), or copies of a participant.
        let all = part.all();
        if !all {
            w.t_eval = w.t;
            w.y_eval = w.y;
            mirror(&mut w.t_eval, &mut w.y_eval, part, first);
        }
        let (t, y) = if all {
            (w.t, &w.y)
        } else {
            (w.t_eval, &w.y_eval)
        };
        if with_f.any() {
            self.report.rhs_calls += 1;
            self.report.rhs_lane_evals += with_f.to_array().iter().filter(|&&p| p).count();
            if with_f.all() {
                self.system.rhs(t, y, &mut w.f0);
            } else {
                self.system.rhs(t, y, &mut w.f_eval);
                select_lanes(&mut w.f0, &w.f_eval, with_f);
            }
        }
        self.report.jacobian_calls += 1;
        if !autonomous {
            self.report.time_derivative_calls += 1;
        }
        let zero = [F64s::splat(0.0); N];
        let rezero = !self.system.fixed_sparsity();
        if rezero {
            w.ft_eval = zero;
        }
        if all {
            let jac = w.lin.jacobian_lanes_mut();
            if rezero {
                *jac = [zero; N];
            }
            self.system
                .jacobian_and_time_derivative(t, y, jac, &mut w.ft_eval);
        } else {
            // Lanes not taking part keep their J (a rejected step's).
            if rezero {
                w.jac_eval = [zero; N];
            }
            self.system
                .jacobian_and_time_derivative(t, y, &mut w.jac_eval, &mut w.ft_eval);
            let jac = w.lin.jacobian_lanes_mut();
            for (dst, src) in jac.iter_mut().zip(&w.jac_eval) {
                select_lanes(dst, src, part);
            }
        }
        if !autonomous {
            select_lanes(&mut w.ft, &w.ft_eval, part);
        }
        w.f0_finite = finite_lanes(&w.f0);
        w.jacobian_finite = finite_lanes(w.lin.jacobian_lanes().as_flattened());
        w.time_derivative_finite = finite_lanes(&w.ft);
    }

    /// A step attempt in every waiting lane, each with its own h.
    #[inline(always)]
    fn attempt_phase(&mut self, controls: &mut [Control; L]) {
        let solver = self.solver;
        let tab = &solver.tableau;
        let w = &mut *self.w;
        self.report.attempts += 1;
        let part_arr: [bool; L] = std::array::from_fn(|l| controls[l].wait == Wait::Attempt);
        let part = Mask::from_array(part_arr);
        let h = F64s::from_fn(|l| if part_arr[l] { controls[l].h } else { 1.0 });
        for (c, &p) in controls.iter_mut().zip(&part_arr) {
            if p {
                c.stats.lu_factorizations += 1;
            }
        }
        let dense_before = w.lin.dense_factorizations;
        let singular = w.lin.factor_lanes(1.0 / (h * tab.gamma), part);
        self.report.dense_factorizations += w.lin.dense_factorizations - dense_before;
        let ok = part & !singular;
        w.q_fresh = false;
        for l in 0..L {
            if part_arr[l] && singular.lane(l) {
                w.outcome[l] = Outcome::Singular;
            }
        }
        let Some(first) = ok.to_array().iter().position(|&o| o) else {
            return;
        };
        let count = solver.stages_per_attempt();
        let system = &*self.system;
        let lin = &w.lin;
        let ft = (!system.is_autonomous()).then_some(&w.ft[..]);
        let evals = step::stages(
            tab,
            &solver.same_point,
            count,
            w.t,
            h,
            &w.y,
            &w.f0,
            ft,
            &mut w.u,
            &mut w.y_stage,
            &mut w.f_stage,
            &mut w.y_new,
            &mut LaneStages {
                system,
                lin,
                ok,
                first,
            },
        );
        let served = ok.to_array().iter().filter(|&&o| o).count();
        self.report.rhs_calls += evals;
        self.report.rhs_lane_evals += evals * served;
        let err = if solver.options.fixed_step.is_some() {
            F64s::splat(0.0)
        } else {
            step::error_norm(
                tab, &w.u, &mut w.err, &w.y, &w.y_new, &self.atol, &self.rtol,
            )
        };
        // The dense-output coefficients of every lane, formed here at the phase's
        // instruction set (forming them when the first lane emits a sample, outside the
        // kernel, ran at the baseline's SSE2 and cost ~9 % of a batch).
        if matches!(tab.dense, DenseOutput::Stages { .. }) {
            step::stage_coefficients(tab, &w.u, &mut w.q);
            w.q_fresh = true;
        }
        let finite = finite_lanes(&w.y_new);
        for l in 0..L {
            if ok.lane(l) {
                controls[l].count_attempt(evals, count);
                w.outcome[l] = if finite[l] {
                    Outcome::Ok(err.lane(l))
                } else {
                    Outcome::NonFinite
                };
            }
        }
    }
}

/// f and the W solves of an attempt phase's stages: lanes outside `ok` are given lane
/// `first`'s stage point.
struct LaneStages<'a, const N: usize, const Q: usize, const L: usize, S: ?Sized>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    system: &'a S,
    lin: &'a MechanicalBlocks<N, Q, F64s<L>>,
    ok: Mask<L>,
    first: usize,
}

impl<const N: usize, const Q: usize, const L: usize, S> step::StageOps<F64s<L>>
    for LaneStages<'_, N, Q, L, S>
where
    S: LaneSystem<N, L> + ?Sized,
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    #[inline(always)]
    fn eval(&mut self, mut t: F64s<L>, y: &mut [F64s<L>], f: &mut [F64s<L>]) {
        mirror(&mut t, y, self.ok, self.first);
        let y: &[F64s<L>; N] = (&*y).try_into().expect("N states");
        let f: &mut [F64s<L>; N] = f.try_into().expect("N states");
        self.system.rhs(t, y, f)
    }

    #[inline(always)]
    fn solve(&mut self, v: &mut [F64s<L>]) {
        self.lin
            .solve_lanes(v.try_into().expect("N states"), self.ok)
    }
}

/// A phase of the lane loop as a [`Kernel`], run at the driver's instruction set: its
/// lane arithmetic (the W factorisation, the stage sums and solves, the error norm) is
/// inlined into it and so compiled for that level. The system's own functions are
/// called, not inlined: a system dispatches them itself (as the arm's lanes do).
enum Phase {
    Eval,
    Derivatives,
    Attempt,
}

struct PhaseRun<'r, 'a, const N: usize, const Q: usize, const L: usize, S: ?Sized>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    phase: Phase,
    lanes: &'r mut Lanes<'a, N, Q, L, S>,
    controls: &'r mut [Control; L],
}

impl<const N: usize, const Q: usize, const L: usize, S> Kernel for PhaseRun<'_, '_, N, Q, L, S>
where
    S: LaneSystem<N, L> + ?Sized,
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    type Output = ();
    #[inline(always)]
    fn run(self) {
        match self.phase {
            Phase::Eval => self.lanes.eval_phase(self.controls),
            Phase::Derivatives => self.lanes.derivatives_phase(self.controls),
            Phase::Attempt => self.lanes.attempt_phase(self.controls),
        }
    }
}

impl<const N: usize, const Q: usize, const L: usize, S> Vectors for Lanes<'_, N, Q, L, S>
where
    S: LaneSystem<N, L> + ?Sized,
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    fn dim(&self) -> usize {
        N
    }

    fn load(&mut self, l: usize) -> Option<(f64, f64)> {
        let task = self.system.load(l)?;
        self.report.tasks += 1;
        set_lane(&mut self.w.y, l, &task.y0);
        Some((task.t0, task.t_end))
    }

    fn t(&self, l: usize) -> f64 {
        self.w.t.lane(l)
    }

    fn set_t(&mut self, l: usize, t: f64) {
        self.w.t.set_lane(l, t);
    }

    fn samples(&self, l: usize) -> &[f64] {
        self.system.sample_times(l)
    }

    fn breakpoints(&self, l: usize) -> &[f64] {
        self.system.breakpoints(l)
    }

    fn enter_piece(&mut self, l: usize, t: f64) {
        let mut y = lane_of(&self.w.y, l);
        self.system.enter_piece(l, t, &mut y);
        set_lane(&mut self.w.y, l, &y);
    }

    fn state_finite(&self, l: usize) -> bool {
        self.w.y.iter().all(|x| x.lane(l).is_finite())
    }

    fn f0_finite(&self, l: usize) -> bool {
        self.w.f0_finite[l]
    }

    fn jacobian_finite(&self, l: usize) -> bool {
        self.w.jacobian_finite[l]
    }

    fn time_derivative_finite(&self, l: usize) -> bool {
        self.w.time_derivative_finite[l]
    }

    fn starting_probe(&self, l: usize, cap: f64) -> (f64, f64) {
        let (y, f0) = (lane_of(&self.w.y, l), lane_of(&self.w.f0, l));
        step::starting_probe(&self.atol, &self.rtol, &y, &f0, &[0.0; N], cap)
    }

    fn probe_norm(&mut self, l: usize, h0: f64) -> f64 {
        let y = lane_of(&self.w.y, l);
        let diff: [f64; N] =
            std::array::from_fn(|k| self.w.f_eval[k].lane(l) - self.w.f0[k].lane(l));
        step::weighted_rms(&self.atol, &self.rtol, &diff, &y, &y) / h0
    }

    fn outcome(&self, l: usize) -> Outcome {
        self.w.outcome[l]
    }

    fn emit_samples(&mut self, l: usize, t: f64, h: f64, t_new: f64, mut next: usize) -> usize {
        let tab = &self.solver.tableau;
        let w = &mut *self.w;
        let (y, y_new) = (lane_of(&w.y, l), lane_of(&w.y_new, l));
        let mut q = [[0.0; N]; 3];
        match tab.dense {
            DenseOutput::Stages { .. } => {
                // One lane-wide formation serves every lane accepting this attempt.
                if !w.q_fresh {
                    step::stage_coefficients(tab, &w.u, &mut w.q);
                    w.q_fresh = true;
                }
                for (r, qr) in q.iter_mut().enumerate() {
                    *qr = lane_of(&w.q[r], l);
                }
            }
            DenseOutput::Hermite => {
                let (f0, f1) = (lane_of(&w.f0, l), lane_of(&w.f_eval, l));
                let [q0, q1, q2] = &mut q;
                step::hermite_coefficients(h, &y, &y_new, &f0, &f1, &mut [q0, q1, q2]);
            }
        }
        let mut out = [0.0; N];
        loop {
            let samples = self.system.sample_times(l);
            if !(next < samples.len() && samples[next] < t_new) {
                break;
            }
            let ts = samples[next];
            step::dense_value((ts - t) / h, &y, &y_new, [&q[0], &q[1], &q[2]], &mut out);
            self.system.observe(l, ts, &out);
            next += 1;
        }
        next
    }

    fn advance(&mut self, l: usize, new_f: NewF) {
        let w = &mut *self.w;
        for k in 0..N {
            w.y[k].set_lane(l, w.y_new[k].lane(l));
            match new_f {
                NewF::Unknown => {}
                NewF::LastStage => w.f0[k].set_lane(l, w.f_stage[k].lane(l)),
                NewF::Hermite => w.f0[k].set_lane(l, w.f_eval[k].lane(l)),
            }
        }
    }

    fn emit_final(&mut self, l: usize, t_end: f64, mut next: usize) -> usize {
        let y = lane_of(&self.w.y, l);
        loop {
            let samples = self.system.sample_times(l);
            if !(next < samples.len() && samples[next] <= t_end) {
                break;
            }
            let ts = samples[next];
            self.system.observe(l, ts, &y);
            next += 1;
        }
        next
    }

    fn finish(&mut self, l: usize, result: Result<Stats, IntegrationError>) {
        let y = lane_of(&self.w.y, l);
        self.system.finish(l, &y, result);
    }
}

impl Rosenbrock {
    /// Runs the tasks of `system` in `L` lanes, each lane with its own step size, until
    /// [`LaneSystem::load`] has returned `None` for every lane; see [`crate::lanes`].
    ///
    /// Every task is integrated exactly (bitwise) as
    /// [`Rosenbrock::integrate_with`]`::<`[`MechanicalBlocks`]`<N, Q>, _, _>`
    /// would integrate the corresponding scalar system from `t0` to `t_end` with the
    /// task's sample times, and its result is reported through [`LaneSystem::observe`]
    /// and [`LaneSystem::finish`]; an invalid task finishes with the scalar solver's
    /// error. Adaptive and fixed-step options and every method are supported.
    ///
    /// Allocates its workspace once per call, nothing per step.
    ///
    /// # Panics
    ///
    /// If `L == 0` or `2Q > N` (as `MechanicalBlocks::new`).
    pub fn integrate_lanes<const N: usize, const Q: usize, const L: usize, S>(
        &self,
        system: &mut S,
    ) -> LaneStats
    where
        S: LaneSystem<N, L> + ?Sized,
        Const<N>: DimMin<Const<N>, Output = Const<N>>,
    {
        self.integrate_lanes_at::<N, Q, L, S>(Isa::current(), system)
    }

    /// [`Rosenbrock::integrate_lanes`] with the driver's lane arithmetic compiled for
    /// `isa` (one the CPU has, see [`Isa::supported`]); the system's functions run at
    /// whatever level the system chooses. The results are bitwise the same at every
    /// level, only the speed differs.
    ///
    /// # Panics
    ///
    /// As [`Rosenbrock::integrate_lanes`], and if the CPU lacks `isa`.
    pub fn integrate_lanes_at<const N: usize, const Q: usize, const L: usize, S>(
        &self,
        isa: Isa,
        system: &mut S,
    ) -> LaneStats
    where
        S: LaneSystem<N, L> + ?Sized,
        Const<N>: DimMin<Const<N>, Output = Const<N>>,
    {
        assert!(L > 0, "integrate_lanes needs at least one lane");
        let zero = [F64s::splat(0.0); N];
        let mut tol = ([f64::NAN; N], [f64::NAN; N]);
        if self.options.rtol.valid(N, |_| true) && self.options.atol.valid(N, |_| true) {
            step::tolerances(&self.options, &mut tol.0, &mut tol.1);
        }
        let mut lanes = Lanes::<N, Q, L, S> {
            solver: self,
            system,
            w: Box::new(Work {
                t: F64s::splat(0.0),
                y: zero,
                f0: zero,
                ft: zero,
                u: [zero; MAX_STAGES],
                y_stage: zero,
                f_stage: zero,
                y_new: zero,
                err: zero,
                q: [zero; 3],
                q_fresh: false,
                t_eval: F64s::splat(0.0),
                y_eval: zero,
                f_eval: zero,
                jac_eval: [zero; N],
                ft_eval: zero,
                f0_finite: [true; L],
                jacobian_finite: [true; L],
                time_derivative_finite: [true; L],
                outcome: [Outcome::Singular; L],
                lin: MechanicalBlocks::with_sizes(),
            }),
            atol: tol.0,
            rtol: tol.1,
            report: LaneStats::default(),
        };
        let autonomous = lanes.system.is_autonomous();
        let mut controls = [Control::new(autonomous); L];
        for (l, c) in controls.iter_mut().enumerate() {
            c.start(self, l, &mut lanes);
        }
        loop {
            let (mut eval, mut derivatives, mut attempt) = (false, false, false);
            for c in &controls {
                match c.wait {
                    Wait::Probe | Wait::Hermite => eval = true,
                    Wait::Derivatives { .. } => derivatives = true,
                    Wait::Attempt => attempt = true,
                    Wait::Idle => {}
                }
            }
            let served = |w: Wait| {
                if eval {
                    matches!(w, Wait::Probe | Wait::Hermite)
                } else if derivatives {
                    matches!(w, Wait::Derivatives { .. })
                } else {
                    w == Wait::Attempt
                }
            };
            let phase = if eval {
                Phase::Eval
            } else if derivatives {
                Phase::Derivatives
            } else if attempt {
                Phase::Attempt
            } else {
                break;
            };
            isa.run(PhaseRun {
                phase,
                lanes: &mut lanes,
                controls: &mut controls,
            });
            for (l, c) in controls.iter_mut().enumerate() {
                if served(c.wait) {
                    c.resume(self, l, &mut lanes);
                }
            }
        }
        lanes.report
    }
}
