//! Lane-parallel integration: `L` independent simulations ("tasks") advanced together, so
//! that one call of a vectorised right-hand side evaluates all of them.
//!
//! The application integrates thousands of short, independent stiff problems. One of
//! them alone is latency-bound (a few hundred flops per f evaluation, a dozen per linear
//! solve), but a model whose f, J and ∂f/∂t are generated over a SIMD lane type evaluates
//! `L` states for about the cost of one or two. [`Rosenbrock::integrate_lanes`] is the
//! integrator side of that: it runs the scalar algorithm of
//! [`Rosenbrock::integrate_with`]`::<`[`MechanicalBlocks`]`<N, Q>, …>` in every lane,
//! with every lane on its own step size, and calls the [`LaneSystem`] once per stage for
//! all lanes.
//!
//! # Storage
//!
//! Lane-minor: state `k` of lane `l` is `y[k][l]` (`[[f64; L]; N]`), the Jacobian entry
//! ∂f_i/∂y_j of lane `l` is `jac[j][i][l]` (column-major like the rest of the crate).
//! Every per-step vector operation (stage assembly, the structured solve, the error norm,
//! the dense-output coefficients) is a loop over lanes inside a loop over states, a
//! fixed-length inner loop over `[f64; L]` that the compiler vectorises. What is
//! inherently per lane is done per lane with scalar code: the control decisions, the
//! `Q × Q` pivoting LU, the dense LU of a lane whose structure fails, and the dense
//! output at sample times. The dense-output coefficients are formed for all lanes at
//! once when at least half of the lanes want samples after an attempt, else only for the
//! lanes that do (both give the same bits).
//!
//! # Per-lane step sizes, phases and refilling
//!
//! Each lane carries the complete control state of one scalar solve (time, step size,
//! Gustafsson controller, rejection counters, piece end, sample cursor, [`Stats`]) and
//! is a small state machine that runs the scalar control flow until it needs an
//! evaluation. A lane then waits for one of three *phases*:
//!
//! 1. **eval** — one f value at a lane-chosen point: the probe f(t + h₀, y + h₀ f₀) of
//!    Hairer's starting-step heuristic (once per piece), or f(t + h, y₁) for cubic
//!    Hermite dense output (ROS3P);
//! 2. **jac** — J and ∂f/∂t at (t, y), and f(t, y) with them for the lanes that need it
//!    (the start of every piece, and of every step whose f₀ is not known from FSAL or
//!    Hermite output): one [`LaneSystem::derivatives`] call when some lane needs f (a
//!    lane needing only J and ∂f/∂t shares it and ignores its f), else
//!    [`LaneSystem::jacobian`] and [`LaneSystem::time_derivative`];
//! 3. **attempt** — factorise `I/(hγ) − J` with the lane's own h and run all stages
//!    (one lane-wide f call per stage), giving y₁ and the error estimate.
//!
//! The driver always runs the lowest-numbered phase some lane waits for, with every lane
//! waiting for it taking part, and then lets those lanes continue. So all active lanes
//! are in every attempt (a lane that just had a step rejected keeps its f₀ and J, as in
//! the scalar solver, and simply skips the eval and jac phases), and the usual step's
//! f₀, J and ∂f/∂t (all invalid after an accepted step) are one `derivatives` call
//! shared by all lanes, which a generated model evaluates for much less than separate
//! f, J and ∂f/∂t calls. Per-task [`Stats`] still count one f, one J and one ∂f/∂t
//! evaluation for it, as the scalar solver does.
//! Only a lane starting a piece costs an extra lane-wide call (its probe) that the others
//! sit out. Lanes that do not take part in a call get a copy of a participant's input,
//! and their output is discarded (or, for J and ∂f/∂t, not copied into their storage).
//!
//! A lane whose task ends (success or error) reports it ([`LaneSystem::finish`]) and asks
//! for the next one ([`LaneSystem::load`]) at once, in the same pass, so all lanes stay
//! busy until the supply runs out; a lane for which `load` returned `None` is not asked
//! again, and from then on only mirrors other lanes' inputs.
//!
//! # Bitwise equality with the scalar path
//!
//! Given a lane system whose f, J and ∂f/∂t are, lane by lane, bitwise those of a scalar
//! [`crate::System`], every task's samples, final state, error and [`Stats`] are bitwise
//! those of `integrate_with::<MechanicalBlocks<N, Q>, _, _>` on that system. This holds
//! because
//!
//! * the control flow of each lane *is* the scalar one (validation, `enter_piece` and
//!   breakpoints, starting step, controller, rejection rules, `max_steps`, `h_min`,
//!   `h_max`, last-step stretch, FSAL, samples at `t_end`), with all scalar decisions
//!   made per lane by the same expressions, and statistics counted only for the lanes an
//!   evaluation served;
//! * every lane-wide vector operation performs, per lane, the same IEEE operations in
//!   the same order as the scalar code (Rust never contracts `a * b + c` into a fused
//!   multiply-add, so vectorising the lane loop does not change a single rounding),
//!   including the skips of zero table coefficients;
//! * the linear algebra reproduces [`MechanicalBlocks`]: the same structure check (per
//!   lane), the same Schur-complement formulas in the same order, the `Q × Q` partial
//!   pivoting LU done per lane by a verbatim copy of the scalar code, and for lanes whose
//!   structure fails or whose shift is below 1 the very same dense nalgebra LU
//!   (`stack_lu`) on that lane's matrix;
//! * no lane reads another lane's data: lanes share calls, never values. A result
//!   therefore does not depend on `L`, on the other tasks, or on the order of loading.
//!
//! The lane system must be deterministic and lane-separable (lane `l`'s outputs may
//! depend only on `t[l]`, `y[·][l]` and the task and piece of lane `l`), which a model
//! evaluated over a SIMD lane type is by construction.
//!
//! # Fixed steps
//!
//! [`Options::fixed_step`] is supported as well (the fixed-step loop of the scalar solver
//! per lane; lanes' pieces then simply have different step counts).
//!
//! # Cost
//!
//! `cargo bench -p rosenbrock --bench lanes -- zzznomatch` (the 12-state test problem of
//! `tests/lanes.rs`, 64 tasks, 13,050 accepted Rodas5P steps; `-C target-cpu=native` on a
//! 2-core Rocket Lake Xeon; the filter skips criterion's groups and keeps the printed
//! split): the driver's own time per task-step (outside f, J and ∂f/∂t, whose lane
//! versions here are the scalar ones called per lane) is 1.44 µs on the scalar path,
//! 1.33 µs at L = 1, 0.58 µs at L = 4 and 0.49 µs at L = 8 (Rodas4: 1.10, 1.01, 0.48,
//! 0.41 µs). 92.5 % (L = 8) to 96.5 % (L = 4) of the lanes of each lane-wide f call serve
//! a task; the rest are starting-step probes and the end of the supply.
//!
//! [`MechanicalBlocks`]: crate::linalg::MechanicalBlocks

use crate::error::{ErrorKind, IntegrationError};
use crate::linalg::{complement_lu, stack_lu};
use crate::options::{Options, Stats};
use crate::solver::{step_factor, weighted_rms, Rosenbrock, MAX_REJECTIONS};
use crate::tableau::{DenseOutput, MAX_STAGES};
use nalgebra::{Const, DimMin, SMatrix, SVectorViewMut, LU};

/// One simulation ("task") to run in a lane: integrate from `t0` to `t_end` starting at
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
/// Storage is lane-minor: `y[k][l]` is state `k` of lane `l`. Lanes that take no part in
/// a call (idle lanes, or lanes waiting for another phase) hold a copy of some
/// participating lane's `t` and `y`; their results are ignored. Lane `l`'s outputs must
/// depend only on `t[l]`, `y[·][l]` and the task (and piece) of lane `l`.
pub trait LaneSystem<const N: usize, const L: usize> {
    /// `dy[k][l] = f_k(t[l], y[·][l])` for every lane.
    fn rhs(&self, t: &[f64; L], y: &[[f64; L]; N], dy: &mut [[f64; L]; N]);

    /// `jac[j][i][l] = ∂f_i/∂y_j` at `(t[l], y[·][l])`; arrives zeroed, so a sparse
    /// Jacobian need only write its nonzeros.
    fn jacobian(&self, t: &[f64; L], y: &[[f64; L]; N], jac: &mut [[[f64; L]; N]; N]);

    /// `dfdt[k][l] = ∂f_k/∂t` at `(t[l], y[·][l])` (exact; there is no finite-difference
    /// default). Arrives zeroed. Never called when [`LaneSystem::is_autonomous`].
    fn time_derivative(&self, t: &[f64; L], y: &[[f64; L]; N], dfdt: &mut [[f64; L]; N]);

    /// f, ∂f/∂y and ∂f/∂t at the same (t, y), all lanes: what a step needs at its start.
    /// The default calls `rhs`, `jacobian` and `time_derivative`; a system that can share
    /// work between them overrides it. `jac` and `dfdt` arrive zeroed.
    ///
    /// The driver calls this whenever lanes need f(t, y) and then J and ∂f/∂t at that
    /// same point (the start of a step that has no FSAL value, and of every piece), and
    /// the separate functions otherwise. An override must therefore give, lane by lane,
    /// bitwise the values `rhs`, `jacobian` and `time_derivative` give, else a task's
    /// result would depend on which of them served it. When
    /// [`LaneSystem::is_autonomous`], `dfdt` is not used (the default leaves it zero,
    /// keeping the promise that `time_derivative` is then never called).
    fn derivatives(
        &self,
        t: &[f64; L],
        y: &[[f64; L]; N],
        dy: &mut [[f64; L]; N],
        jac: &mut [[[f64; L]; N]; N],
        dfdt: &mut [[f64; L]; N],
    ) {
        self.rhs(t, y, dy);
        self.jacobian(t, y, jac);
        if !self.is_autonomous() {
            self.time_derivative(t, y, dfdt);
        }
    }

    /// True when f does not depend on t (as [`crate::System::is_autonomous`]).
    fn is_autonomous(&self) -> bool {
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

    /// Sample times (ascending) of the task in `lane`, as the scalar `sample_times`.
    fn sample_times(&self, _lane: usize) -> &[f64] {
        &[]
    }

    /// The dense-output value at a sample time of the task in `lane`, as the scalar
    /// observer gets it.
    fn observe(&mut self, _lane: usize, _t: f64, _y: &[f64; N]) {}

    /// The task in `lane` ended: `y` is the final state, or on error the last accepted
    /// state (at the error's `t`), exactly as the scalar solver leaves its `y`.
    fn finish(&mut self, lane: usize, y: &[f64; N], result: Result<Stats, IntegrationError>);
}

/// Work of the lane driver itself (one [`Rosenbrock::integrate_lanes`] call), for
/// judging how well the lanes were used. Per-task work is in each task's [`Stats`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LaneStats {
    /// Tasks loaded (including invalid ones).
    pub tasks: usize,
    /// Lane-wide calls of [`LaneSystem::rhs`] by the driver (stages, starting-step
    /// probes, Hermite output, and f(t, y) where J is still valid).
    pub rhs_calls: usize,
    /// Lanes served an f value by those calls and by [`LaneSystem::derivatives`],
    /// summed: equals the sum of the tasks' `Stats::rhs_evals`.
    /// `rhs_lane_evals / (L · (rhs_calls + derivatives_calls))` is the lane utilisation.
    pub rhs_lane_evals: usize,
    /// Lane-wide calls of [`LaneSystem::jacobian`] by the driver (lanes that need J and
    /// ∂f/∂t but not f, none of them with a lane that needs all three).
    pub jacobian_calls: usize,
    /// Lane-wide calls of [`LaneSystem::time_derivative`] by the driver (as
    /// `jacobian_calls`, for a non-autonomous system).
    pub time_derivative_calls: usize,
    /// Lane-wide calls of [`LaneSystem::derivatives`]: the f, J and ∂f/∂t at the start
    /// of the usual step. Calls the default makes from inside it are not counted in
    /// the three counters above.
    pub derivatives_calls: usize,
    /// Lanes served f, J and ∂f/∂t together by those calls, summed (lanes that only
    /// needed J and ∂f/∂t and shared such a call are not counted).
    pub derivatives_lane_evals: usize,
    /// Attempt phases (lane-wide factorisation plus stages).
    pub attempts: usize,
    /// Lane factorisations that used the dense LU fallback (structure broken in the
    /// lane's Jacobian, or shift < 1), out of the tasks' `Stats::lu_factorizations`.
    pub dense_factorizations: usize,
}

type V<const N: usize, const L: usize> = [[f64; L]; N];

/// What a lane waits for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Wait {
    /// No task.
    Idle,
    /// Eval phase: f(t, y).
    F0,
    /// Eval phase: the starting-step probe f(t + h₀, y + h₀ f₀).
    Probe,
    /// Eval phase: f(t_new, y_new) for Hermite dense output.
    Hermite,
    /// Jac phase: f, J and ∂f/∂t at (t, y), by one `derivatives` call.
    Derivs,
    /// Jac phase: J and ∂f/∂t at (t, y) (f₀ is valid).
    Jac,
    /// Attempt phase.
    Attempt,
}

impl Wait {
    fn is_eval(self) -> bool {
        matches!(self, Wait::F0 | Wait::Probe | Wait::Hermite)
    }
}

/// Where `prepare` continues once f₀, J and ∂f/∂t are valid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum After {
    /// The starting step of an adaptive piece.
    Initial,
    /// A step attempt.
    Attempt,
}

/// Result of a lane's last attempt.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Outcome {
    Ok,
    Singular,
    NonFinite,
}

/// The next thing a lane's control flow does.
enum Go {
    Load,
    PieceLoop,
    PieceDone,
    StepTop,
    Prepare,
    AfterAccept,
    Blocked,
}

/// The scalar control state of one lane (one solve).
#[derive(Clone, Copy, Debug)]
struct Lane {
    wait: Wait,
    after: After,
    /// `load` returned `None`: never ask again.
    exhausted: bool,
    t_end: f64,
    /// End of the current piece.
    end: f64,
    stats: Stats,
    next_sample: usize,
    f0_valid: bool,
    jac_valid: bool,
    /// Step size (of the next or current attempt).
    h: f64,
    /// The current attempt lands on the end of the piece.
    last: bool,
    /// Controller (as `solver::Controller`).
    ctl_accepted: usize,
    h_acc: f64,
    err_acc: f64,
    ctl_rejected: bool,
    singular_in_a_row: usize,
    rejected_in_a_row: usize,
    last_failure_non_finite: bool,
    /// h / h_new of the accepted step, applied after its accept completes.
    fac: f64,
    /// Starting-step heuristic, between its two halves.
    h0: f64,
    d1: f64,
    cap: f64,
    /// Fixed-step piece: start, length, step count, steps done.
    piece_start: f64,
    piece_len: f64,
    piece_steps: usize,
    piece_k: usize,
    /// End time of the attempt being accepted.
    t_new: f64,
    /// FSAL value available at the accepted point.
    have_fsal: bool,
    outcome: Outcome,
}

impl Lane {
    fn new() -> Self {
        Lane {
            wait: Wait::Idle,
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
            have_fsal: false,
            outcome: Outcome::Ok,
        }
    }
}

/// The linear algebra of [`crate::linalg::MechanicalBlocks`], lane by lane.
struct LaneBlocks<const N: usize, const Q: usize, const L: usize>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    shift: [f64; L],
    /// 1/shift.
    hp: [f64; L],
    d_inv: V<N, L>,
    /// G = J_zq·h' + J_zv, `g[k][c][l]`.
    g: [[[f64; L]; Q]; N],
    /// LU of the complement, `s_lu[r][c][l]`, and each lane's row permutation,
    /// `perm[i][l]` (lane-major, so that `solve` permutes by lane-wide selects).
    s_lu: [[[f64; L]; Q]; Q],
    perm: [[usize; L]; Q],
    /// Lanes solved by the dense LU (structure fails or shift < 1), and their LUs.
    dense: [bool; L],
    dense_lu: [Option<LU<f64, Const<N>, Const<N>>>; L],
    /// Some lane of the last factorisation uses the structured solve.
    any_structured: bool,
}

impl<const N: usize, const Q: usize, const L: usize> LaneBlocks<N, Q, L>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    fn new() -> Self {
        let mut perm = [[0usize; L]; Q];
        for (i, p) in perm.iter_mut().enumerate() {
            *p = [i; L];
        }
        LaneBlocks {
            shift: [1.0; L],
            hp: [1.0; L],
            d_inv: [[0.0; L]; N],
            g: [[[0.0; L]; Q]; N],
            s_lu: [[[0.0; L]; Q]; Q],
            perm,
            dense: [false; L],
            dense_lu: std::array::from_fn(|_| None),
            any_structured: false,
        }
    }

    /// Factorises `shift[l]·I − J[l]` for the lanes in `part`; returns the lanes whose
    /// matrix is singular (as `MechanicalBlocks::factor` returning `Err`).
    fn factor(
        &mut self,
        jac: &[[[f64; L]; N]; N],
        shift: &[f64; L],
        part: &[bool; L],
        dense_count: &mut usize,
    ) -> [bool; L] {
        let mut singular = [false; L];
        self.shift = *shift;
        // The structure check of MechanicalBlocks::structured, per lane.
        let mut broken = [false; L];
        for i in 0..Q {
            for j in 0..N {
                let want = if j == Q + i { 1.0 } else { 0.0 };
                let col = &jac[j][i];
                for l in 0..L {
                    broken[l] |= col[l] != want;
                }
            }
        }
        for j in 2 * Q..N {
            for i in 2 * Q..N {
                if i != j {
                    let col = &jac[j][i];
                    for l in 0..L {
                        broken[l] |= col[l] != 0.0;
                    }
                }
            }
        }
        self.any_structured = false;
        for l in 0..L {
            self.dense[l] = shift[l] < 1.0 || broken[l];
            if !part[l] {
                continue;
            }
            if self.dense[l] {
                *dense_count += 1;
                let m = SMatrix::<f64, N, N>::from_fn(|i, j| jac[j][i][l]);
                self.dense_lu[l] = stack_lu(&m, shift[l]);
                singular[l] = self.dense_lu[l].is_none();
            } else {
                self.dense_lu[l] = None;
                self.any_structured = true;
            }
        }
        if !self.any_structured {
            return singular;
        }
        for l in 0..L {
            self.hp[l] = 1.0 / shift[l];
        }
        let hp = self.hp;
        // Row by row through locals, with opaque row counts (as in `axpy_lanes`): fully
        // unrolled, the SLP vectoriser packed equal lanes of different rows (shared
        // factors) into gathers and broadcasts; one row per iteration is packed `ymm`
        // arithmetic over the lanes. Same operations in the same order per lane.
        let mut d_bad = [false; L];
        let internal = std::hint::black_box(N - 2 * Q);
        for k in (2 * Q..N).take(internal) {
            let jkk = jac[k][k];
            let mut di = [0.0; L];
            for l in 0..L {
                let d = shift[l] - jkk[l];
                d_bad[l] |= !(d.is_finite() && d != 0.0);
                di[l] = 1.0 / d;
            }
            self.d_inv[k] = di;
            for c in 0..Q {
                let (jq, jv) = (jac[c][k], jac[Q + c][k]);
                let mut g = [0.0; L];
                for l in 0..L {
                    g[l] = jq[l] * hp[l] + jv[l];
                }
                self.g[k][c] = g;
            }
        }
        // J_vz·D⁻¹ per row of S, then each entry's sum over the internal states.
        let mut s = [[[0.0; L]; Q]; Q];
        let rows = std::hint::black_box(Q);
        for r in (0..Q).take(rows) {
            for c in 0..Q {
                let (jvv, jvq) = (jac[Q + c][Q + r], jac[c][Q + r]);
                let mut x = [0.0; L];
                for l in 0..L {
                    x[l] = -jvv[l] - jvq[l] * hp[l];
                }
                for k in (2 * Q..N).take(internal) {
                    let (jvz, di, g) = (jac[k][Q + r], self.d_inv[k], self.g[k][c]);
                    for l in 0..L {
                        x[l] -= jvz[l] * di[l] * g[l];
                    }
                }
                if r == c {
                    for l in 0..L {
                        x[l] += shift[l];
                    }
                }
                s[r][c] = x;
            }
        }
        // The Q × Q partial-pivoting LU, per lane, verbatim from MechanicalBlocks.
        for l in 0..L {
            if !part[l] || self.dense[l] {
                continue;
            }
            if d_bad[l] {
                singular[l] = true;
                continue;
            }
            let mut sl = [[0.0; Q]; Q];
            for r in 0..Q {
                for c in 0..Q {
                    sl[r][c] = s[r][c][l];
                }
            }
            match complement_lu(sl) {
                Some((lu, perm)) => {
                    for r in 0..Q {
                        for c in 0..Q {
                            self.s_lu[r][c][l] = lu[r][c];
                        }
                    }
                    for (i, &p) in perm.iter().enumerate() {
                        self.perm[i][l] = p;
                    }
                }
                None => singular[l] = true,
            }
        }
        singular
    }

    /// Overwrites `rhs` with `W⁻¹ rhs` in the lanes of `ok` (others get garbage), as
    /// `MechanicalBlocks::solve` lane by lane.
    fn solve(&self, jac: &[[[f64; L]; N]; N], rhs: &mut V<N, L>, ok: &[bool; L]) {
        let mut saved = [[0.0; N]; L];
        let mut any_dense = false;
        for l in 0..L {
            if ok[l] && self.dense[l] {
                any_dense = true;
                for k in 0..N {
                    saved[l][k] = rhs[k][l];
                }
            }
        }
        if self.any_structured {
            self.solve_structured(jac, rhs);
        }
        if any_dense {
            for l in 0..L {
                if !(ok[l] && self.dense[l]) {
                    continue;
                }
                let lu = self.dense_lu[l].as_ref().expect("dense lane factorised");
                let mut b = SVectorViewMut::<f64, N>::from_slice(&mut saved[l]);
                lu.solve_mut(&mut b);
                for k in 0..N {
                    rhs[k][l] = saved[l][k];
                }
            }
        }
    }

    /// The structured solve of `MechanicalBlocks::solve` in every lane.
    ///
    /// Rows are loaded into locals and the row loops run to opaque counts, as in
    /// `axpy_lanes`: unrolled, LLVM paired equal lanes of different rows (they share
    /// `r1[c][l]`, `q[k][l]`, `x[c][l]`) into masked gathers and broadcasts. Every lane
    /// does the operations of the scalar solve in its order.
    #[inline]
    fn solve_structured(&self, jac: &[[[f64; L]; N]; N], rhs: &mut V<N, L>) {
        let hp = self.hp;
        let internal = std::hint::black_box(N - 2 * Q);
        let mut r1 = [[0.0; L]; Q];
        for i in 0..Q {
            let ri = rhs[i];
            for l in 0..L {
                r1[i][l] = ri[l] * hp[l];
            }
        }
        let mut q = [[0.0; L]; N];
        for k in (2 * Q..N).take(internal) {
            let mut x = rhs[k];
            for c in 0..Q {
                let (j, rc) = (jac[c][k], r1[c]);
                for l in 0..L {
                    x[l] += j[l] * rc[l];
                }
            }
            let di = self.d_inv[k];
            for l in 0..L {
                x[l] *= di[l];
            }
            q[k] = x;
        }
        let mut b = [[0.0; L]; Q];
        let rows = std::hint::black_box(Q);
        for r in (0..Q).take(rows) {
            let mut x = rhs[Q + r];
            for c in 0..Q {
                let (j, rc) = (jac[c][Q + r], r1[c]);
                for l in 0..L {
                    x[l] += j[l] * rc[l];
                }
            }
            for k in (2 * Q..N).take(internal) {
                let (j, qk) = (jac[k][Q + r], q[k]);
                for l in 0..L {
                    x[l] += j[l] * qk[l];
                }
            }
            b[r] = x;
        }
        // x[i] = b[perm[i]] per lane, as selects.
        let mut x = [[0.0; L]; Q];
        for i in 0..Q {
            let p = self.perm[i];
            let mut xi = b[Q - 1];
            for (r, br) in b.iter().enumerate().take(Q - 1) {
                for l in 0..L {
                    xi[l] = if p[l] == r { br[l] } else { xi[l] };
                }
            }
            x[i] = xi;
        }
        for i in 0..Q {
            let mut xi = x[i];
            for c in 0..i {
                let (s, xc) = (self.s_lu[i][c], x[c]);
                for l in 0..L {
                    xi[l] -= s[l] * xc[l];
                }
            }
            x[i] = xi;
        }
        for i in (0..Q).rev() {
            let mut xi = x[i];
            for c in i + 1..Q {
                let (s, xc) = (self.s_lu[i][c], x[c]);
                for l in 0..L {
                    xi[l] -= s[l] * xc[l];
                }
            }
            let d = self.s_lu[i][i];
            for l in 0..L {
                xi[l] /= d[l];
            }
            x[i] = xi;
        }
        for i in 0..Q {
            let (r, xi) = (r1[i], x[i]);
            let mut a = [0.0; L];
            for l in 0..L {
                a[l] = r[l] + xi[l] * hp[l];
            }
            rhs[i] = a;
            rhs[Q + i] = xi;
        }
        for k in (2 * Q..N).take(internal) {
            let mut gb = [0.0; L];
            for c in 0..Q {
                let (g, xc) = (self.g[k][c], x[c]);
                for l in 0..L {
                    gb[l] += g[l] * xc[l];
                }
            }
            let (qk, di) = (q[k], self.d_inv[k]);
            let mut z = [0.0; L];
            for l in 0..L {
                z[l] = qk[l] + di[l] * gb[l];
            }
            rhs[k] = z;
        }
    }
}

/// Vectors of the lanes.
struct Work<const N: usize, const Q: usize, const L: usize>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    t: [f64; L],
    y: V<N, L>,
    f0: V<N, L>,
    ft: V<N, L>,
    jac: [[[f64; L]; N]; N],
    /// Lanes whose J (∂f/∂t) from the last jac phase is finite.
    jac_finite: [bool; L],
    ft_finite: [bool; L],
    u: [V<N, L>; MAX_STAGES],
    y_stage: V<N, L>,
    f_stage: V<N, L>,
    t_stage: [f64; L],
    y_new: V<N, L>,
    err: V<N, L>,
    err_norm: [f64; L],
    q: [V<N, L>; 3],
    /// Inputs and output of eval and (partial) jac phases.
    t_eval: [f64; L],
    y_eval: V<N, L>,
    f_eval: V<N, L>,
    jac_tmp: [[[f64; L]; N]; N],
    ft_tmp: V<N, L>,
    h: [f64; L],
    lin: LaneBlocks<N, Q, L>,
}

impl<const N: usize, const Q: usize, const L: usize> Work<N, Q, L>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    fn new() -> Box<Self> {
        let z = [[0.0; L]; N];
        Box::new(Work {
            t: [0.0; L],
            y: z,
            f0: z,
            ft: z,
            jac: [z; N],
            jac_finite: [true; L],
            ft_finite: [true; L],
            u: [z; MAX_STAGES],
            y_stage: z,
            f_stage: z,
            t_stage: [0.0; L],
            y_new: z,
            err: z,
            err_norm: [0.0; L],
            q: [z; 3],
            t_eval: [0.0; L],
            y_eval: z,
            f_eval: z,
            jac_tmp: [z; N],
            ft_tmp: z,
            h: [1.0; L],
            lin: LaneBlocks::new(),
        })
    }
}

fn lane_of<const N: usize, const L: usize>(v: &V<N, L>, l: usize) -> [f64; N] {
    std::array::from_fn(|k| v[k][l])
}

fn set_lane<const N: usize, const L: usize>(v: &mut V<N, L>, l: usize, x: &[f64; N]) {
    for k in 0..N {
        v[k][l] = x[k];
    }
}

fn copy_lane<const N: usize, const L: usize>(dst: &mut V<N, L>, src: &V<N, L>, l: usize) {
    for k in 0..N {
        dst[k][l] = src[k][l];
    }
}

/// Copies lane `from` of `v` (and of `t`) into every lane not in `part`.
fn mirror<const N: usize, const L: usize>(
    t: &mut [f64; L],
    v: &mut V<N, L>,
    part: &[bool; L],
    from: usize,
) {
    for l in 0..L {
        if !part[l] {
            t[l] = t[from];
            for k in 0..N {
                v[k][l] = v[k][from];
            }
        }
    }
}

// The lane-wide `y += a · x` of the stage assembly, the solution, the error estimate and
// the dense output. Functions of their own because `y` and `x` are then references the
// compiler knows not to overlap, so the lane loop vectorises; written inline in
// `attempt_phase`, where both point into the one workspace, it stayed scalar. Rust never
// contracts `a * b + c` into a fused multiply-add, so every lane still rounds exactly as
// the scalar `y[k] += a * x[k]`.

/// `y += a · x`, one coefficient for all lanes.
#[inline]
fn axpy<const N: usize, const L: usize>(y: &mut V<N, L>, a: f64, x: &V<N, L>) {
    for (yk, xk) in y.iter_mut().zip(x) {
        for l in 0..L {
            yk[l] += a * xk[l];
        }
    }
}

/// `y += a · x` with a coefficient per lane.
///
/// The row count goes through `black_box`: with all `N × L` updates unrolled, LLVM's
/// SLP vectoriser pairs equal lanes of different rows (they share `a[l]`) and emits a
/// shuffle-heavy mix of scalar and 128-bit code; one row per opaque loop iteration
/// becomes two `ymm` (or one `zmm`) multiply-adds per row at L = 8.
#[inline]
fn axpy_lanes<const N: usize, const L: usize>(y: &mut V<N, L>, a: &[f64; L], x: &V<N, L>) {
    let rows = std::hint::black_box(N);
    for (yk, xk) in y.iter_mut().zip(x).take(rows) {
        // Rows through locals: once inlined, `y` and `x` may point into the same
        // workspace for all the compiler knows, and it must not reorder the stores.
        let (mut r, xr) = (*yk, *xk);
        for l in 0..L {
            r[l] += a[l] * xr[l];
        }
        *yk = r;
    }
}

/// `y += a · x` in the lanes where `a` is nonzero; the others keep `y` (as the scalar
/// code, which skips a zero coefficient, and `0 · ∞` would otherwise give NaN).
#[inline]
fn axpy_lanes_nonzero<const N: usize, const L: usize>(y: &mut V<N, L>, a: &[f64; L], x: &V<N, L>) {
    // Opaque row count: as in `axpy_lanes`.
    let rows = std::hint::black_box(N);
    for (yk, xk) in y.iter_mut().zip(x).take(rows) {
        let (mut r, xr) = (*yk, *xk);
        for l in 0..L {
            let s = r[l] + a[l] * xr[l];
            r[l] = if a[l] != 0.0 { s } else { r[l] };
        }
        *yk = r;
    }
}

/// `dst[k][l] = src[k][l]` in the lanes of `take`, row by row (lane-wide blends; lane by
/// lane, the strided copies became gathers and scatters).
#[inline]
fn select_lanes<const N: usize, const L: usize>(
    dst: &mut V<N, L>,
    src: &V<N, L>,
    take: &[bool; L],
) {
    // Opaque row count: as in `axpy_lanes`.
    let rows = std::hint::black_box(N);
    for (d, s) in dst.iter_mut().zip(src).take(rows) {
        let (mut r, sr) = (*d, *s);
        for l in 0..L {
            r[l] = if take[l] { sr[l] } else { r[l] };
        }
        *d = r;
    }
}

/// `finite[l] && every v[k][l] is finite`. Sums `x − x` per lane (exactly +0 for a
/// finite x, NaN for ±∞ and NaN, and NaN stays NaN), so the scan is lane-wide adds.
#[inline]
#[allow(clippy::eq_op)] // x − x is the test
fn and_finite<const N: usize, const L: usize>(finite: [bool; L], v: &V<N, L>) -> [bool; L] {
    let mut acc = [0.0; L];
    for row in v {
        let r = *row;
        for l in 0..L {
            acc[l] += r[l] - r[l];
        }
    }
    std::array::from_fn(|l| finite[l] && acc[l] == 0.0)
}

fn all_finite<const N: usize, const L: usize>(v: &V<N, L>, l: usize) -> bool {
    (0..N).all(|k| v[k][l].is_finite())
}

/// A running `integrate_lanes` call.
struct Driver<'a, const N: usize, const Q: usize, const L: usize, S: ?Sized>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    solver: &'a Rosenbrock,
    system: &'a mut S,
    w: Box<Work<N, Q, L>>,
    lanes: [Lane; L],
    autonomous: bool,
    /// Stages run per attempt (all of them, or the fixed-step subset).
    stages: usize,
    /// Tolerances per component (unused when the options are invalid: every task then
    /// fails validation).
    atol: [f64; N],
    rtol: [f64; N],
    /// The dense-output coefficients `q` of the last attempt phase are computed.
    q_fresh: bool,
    /// Form `q` for all lanes at once after this attempt (else per accepting lane).
    q_lane_wide: bool,
    report: LaneStats,
}

impl Rosenbrock {
    /// Runs the tasks of `system` in `L` lanes, each lane with its own step size, until
    /// [`LaneSystem::load`] has returned `None` for every lane; see [`crate::lanes`].
    ///
    /// Every task is integrated exactly (bitwise) as
    /// [`Rosenbrock::integrate_with`]`::<`[`crate::linalg::MechanicalBlocks`]`<N, Q>, _, _>`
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
        assert!(L > 0, "integrate_lanes needs at least one lane");
        assert!(2 * Q <= N, "integrate_lanes::<{N}, {Q}, _>: 2Q exceeds N");
        let o = &self.options;
        let tol = |t: &crate::Tolerance| -> [f64; N] {
            if t.valid(N, |_| true) {
                std::array::from_fn(|k| t.at(k))
            } else {
                [f64::NAN; N]
            }
        };
        let mut d = Driver::<N, Q, L, S> {
            solver: self,
            autonomous: system.is_autonomous(),
            system,
            w: Work::new(),
            lanes: [Lane::new(); L],
            stages: if o.fixed_step.is_some() {
                self.fixed_stages
            } else {
                self.tableau.stages
            },
            atol: tol(&o.atol),
            rtol: tol(&o.rtol),
            q_fresh: false,
            q_lane_wide: false,
            report: LaneStats::default(),
        };
        for l in 0..L {
            d.run_lane(l, Go::Load);
        }
        loop {
            let (mut eval, mut jac, mut attempt) = (false, false, false);
            for lane in &d.lanes {
                eval |= lane.wait.is_eval();
                jac |= matches!(lane.wait, Wait::Derivs | Wait::Jac);
                attempt |= lane.wait == Wait::Attempt;
            }
            if eval {
                d.eval_phase();
            } else if jac {
                d.jac_phase();
            } else if attempt {
                d.attempt_phase();
            } else {
                break;
            }
        }
        d.report
    }
}

impl<'a, const N: usize, const Q: usize, const L: usize, S> Driver<'a, N, Q, L, S>
where
    S: LaneSystem<N, L> + ?Sized,
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    fn options(&self) -> &'a Options {
        &self.solver.options
    }

    /// Runs lane `l`'s control flow from `go` until it waits for a phase or is idle.
    fn run_lane(&mut self, l: usize, mut go: Go) {
        loop {
            go = match go {
                Go::Load => self.load(l),
                Go::PieceLoop => self.piece_loop(l),
                Go::PieceDone => self.piece_done(l),
                Go::StepTop => self.step_top(l),
                Go::Prepare => self.prepare(l),
                Go::AfterAccept => self.after_accept(l),
                Go::Blocked => return,
            }
        }
    }

    fn block(&mut self, l: usize, wait: Wait) -> Go {
        self.lanes[l].wait = wait;
        Go::Blocked
    }

    /// Ends the task in lane `l` with an error (as `Run::fail`).
    fn fail(&mut self, l: usize, kind: ErrorKind) -> Go {
        let err = IntegrationError {
            kind,
            t: self.w.t[l],
            stats: self.lanes[l].stats,
        };
        let y = lane_of(&self.w.y, l);
        self.system.finish(l, &y, Err(err));
        Go::Load
    }

    /// Loads the next task (as the start of `Rosenbrock::run`).
    fn load(&mut self, l: usize) -> Go {
        self.lanes[l].wait = Wait::Idle;
        if self.lanes[l].exhausted {
            return Go::Blocked;
        }
        let Some(task) = self.system.load(l) else {
            self.lanes[l].exhausted = true;
            return Go::Blocked;
        };
        self.report.tasks += 1;
        let valid = {
            let samples = self.system.sample_times(l);
            self.solver.validate(N, task.t0, task.t_end, samples)
        };
        if let Err(reason) = valid {
            let err = IntegrationError {
                kind: ErrorKind::InvalidInput { reason },
                t: task.t0,
                stats: Stats::default(),
            };
            self.system.finish(l, &task.y0, Err(err));
            return Go::Load;
        }
        let next_sample = self
            .system
            .sample_times(l)
            .partition_point(|&s| s < task.t0);
        let lane = &mut self.lanes[l];
        *lane = Lane {
            t_end: task.t_end,
            next_sample,
            ..Lane::new()
        };
        let mut y = task.y0;
        self.system.enter_piece(l, task.t0, &mut y);
        self.w.t[l] = task.t0;
        set_lane(&mut self.w.y, l, &y);
        Go::PieceLoop
    }

    /// The top of the piece loop of `Rosenbrock::run`.
    fn piece_loop(&mut self, l: usize) -> Go {
        if !all_finite(&self.w.y, l) {
            return self.fail(l, ErrorKind::NonFiniteState { what: "state" });
        }
        let t = self.w.t[l];
        let t_end = self.lanes[l].t_end;
        let end = self
            .system
            .breakpoints(l)
            .iter()
            .copied()
            .find(|&b| b > t && b < t_end)
            .unwrap_or(t_end);
        let fixed = self.options().fixed_step;
        let lane = &mut self.lanes[l];
        lane.end = end;
        lane.f0_valid = false;
        lane.jac_valid = false;
        if end <= t {
            return Go::PieceDone;
        }
        match fixed {
            Some(h_max) => {
                // As fixed_piece.
                let len = end - t;
                lane.piece_start = t;
                lane.piece_len = len;
                lane.piece_steps =
                    ((len / h_max) * (1.0 - 4.0 * f64::EPSILON)).ceil().max(1.0) as usize;
                lane.piece_k = 0;
                Go::StepTop
            }
            None => {
                lane.after = After::Initial;
                Go::Prepare
            }
        }
    }

    /// The end of a piece in `Rosenbrock::run`.
    fn piece_done(&mut self, l: usize) -> Go {
        let end = self.lanes[l].end;
        self.w.t[l] = end;
        if end >= self.lanes[l].t_end {
            // Samples at t_end itself: the final state.
            let y = lane_of(&self.w.y, l);
            let t_end = self.lanes[l].t_end;
            loop {
                let samples = self.system.sample_times(l);
                let i = self.lanes[l].next_sample;
                if !(i < samples.len() && samples[i] <= t_end) {
                    break;
                }
                let ts = samples[i];
                self.system.observe(l, ts, &y);
                self.lanes[l].next_sample += 1;
            }
            let stats = self.lanes[l].stats;
            self.system.finish(l, &y, Ok(stats));
            return Go::Load;
        }
        let mut y = lane_of(&self.w.y, l);
        self.system.enter_piece(l, end, &mut y);
        set_lane(&mut self.w.y, l, &y);
        Go::PieceLoop
    }

    /// As `Run::prepare`: waits for f₀, then J and ∂f/∂t, then continues.
    fn prepare(&mut self, l: usize) -> Go {
        let lane = &mut self.lanes[l];
        if !lane.f0_valid {
            // f₀ and J always go invalid together (accept, piece start), so this is
            // one combined evaluation; the F0 wait is kept for a valid J nonetheless.
            let wait = if lane.jac_valid {
                Wait::F0
            } else {
                Wait::Derivs
            };
            return self.block(l, wait);
        }
        if !lane.jac_valid {
            return self.block(l, Wait::Jac);
        }
        match lane.after {
            After::Initial => self.initial_step(l),
            After::Attempt => {
                lane.last_failure_non_finite = false;
                self.block(l, Wait::Attempt)
            }
        }
    }

    fn on_f0(&mut self, l: usize) -> Go {
        self.lanes[l].stats.rhs_evals += 1;
        if !all_finite(&self.w.f0, l) {
            return self.fail(l, ErrorKind::NonFiniteState { what: "f(t, y)" });
        }
        self.lanes[l].f0_valid = true;
        Go::Prepare
    }

    /// f₀, J and ∂f/∂t from one `derivatives` call: counted and checked in the order
    /// of `Run::prepare` (which would not have evaluated J after a non-finite f₀).
    fn on_derivs(&mut self, l: usize) -> Go {
        match self.on_f0(l) {
            Go::Prepare => self.on_jac(l),
            failed => failed,
        }
    }

    fn on_jac(&mut self, l: usize) -> Go {
        self.lanes[l].stats.jacobian_evals += 1;
        if !self.w.jac_finite[l] {
            return self.fail(l, ErrorKind::NonFiniteState { what: "Jacobian" });
        }
        if !self.autonomous {
            self.lanes[l].stats.time_derivative_evals += 1;
            if !self.w.ft_finite[l] {
                return self.fail(l, ErrorKind::NonFiniteState { what: "df/dt" });
            }
        }
        self.lanes[l].jac_valid = true;
        Go::Prepare
    }

    /// First half of `Run::initial_step`, up to the probe evaluation.
    fn initial_step(&mut self, l: usize) -> Go {
        let o = &self.solver.options;
        let t = self.w.t[l];
        let lane = &mut self.lanes[l];
        let cap = o.h_max.min(lane.end - t);
        if let Some(h0) = o.h0 {
            lane.h = h0.min(cap);
            return self.start_controller(l);
        }
        let y = lane_of(&self.w.y, l);
        let f0 = lane_of(&self.w.f0, l);
        let zeros = [0.0; N];
        let d0 = weighted_rms(o, &y, &y, &zeros);
        let d1 = weighted_rms(o, &f0, &y, &zeros);
        let fallback = 1e-6 * cap;
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(cap);
        let h0 = if h0 > 0.0 { h0 } else { fallback };
        lane.h0 = h0;
        lane.d1 = d1;
        lane.cap = cap;
        self.block(l, Wait::Probe)
    }

    /// Second half of `Run::initial_step`, with the probe value in `f_eval`.
    fn on_probe(&mut self, l: usize) -> Go {
        let o = &self.solver.options;
        let lane = &mut self.lanes[l];
        lane.stats.rhs_evals += 1;
        let (h0, d1, cap) = (lane.h0, lane.d1, lane.cap);
        let fallback = 1e-6 * cap;
        let y = lane_of(&self.w.y, l);
        let diff: [f64; N] = std::array::from_fn(|k| self.w.f_eval[k][l] - self.w.f0[k][l]);
        let d2 = weighted_rms(o, &diff, &y, &y) / h0;
        lane.h = if !d2.is_finite() {
            h0
        } else {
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
        };
        self.start_controller(l)
    }

    /// The set-up of `Run::adaptive_piece` after the starting step.
    fn start_controller(&mut self, l: usize) -> Go {
        let lane = &mut self.lanes[l];
        lane.ctl_accepted = 0;
        lane.h_acc = lane.h;
        lane.err_acc = 1.0;
        lane.ctl_rejected = false;
        lane.singular_in_a_row = 0;
        lane.rejected_in_a_row = 0;
        lane.last_failure_non_finite = false;
        Go::StepTop
    }

    /// The top of the step loop of `adaptive_piece` or `fixed_piece`.
    fn step_top(&mut self, l: usize) -> Go {
        let o = &self.solver.options;
        let (h_min, max_steps, fixed) = (o.h_min, o.max_steps, o.fixed_step.is_some());
        let t = self.w.t[l];
        let lane = &mut self.lanes[l];
        if fixed {
            let k = lane.piece_k;
            if k == lane.piece_steps {
                return Go::PieceDone;
            }
            if lane.stats.steps() >= max_steps {
                return self.fail(l, ErrorKind::TooManySteps { max_steps });
            }
            let (start, len, steps, end) =
                (lane.piece_start, lane.piece_len, lane.piece_steps, lane.end);
            let t_new = if k + 1 == steps {
                end
            } else {
                start + len * (k + 1) as f64 / steps as f64
            };
            lane.t_new = t_new;
            lane.h = t_new - t;
            lane.after = After::Attempt;
            return Go::Prepare;
        }
        if lane.stats.steps() >= max_steps {
            return self.fail(l, ErrorKind::TooManySteps { max_steps });
        }
        let end = lane.end;
        let last = t + 1.0001 * lane.h >= end;
        if last {
            lane.h = end - t;
        }
        lane.last = last;
        let h = lane.h;
        let h_floor = h_min.max(16.0 * f64::EPSILON * t.abs());
        if (h < h_floor || lane.rejected_in_a_row > MAX_REJECTIONS) && !last {
            let kind = if lane.last_failure_non_finite {
                ErrorKind::NonFiniteState { what: "state" }
            } else {
                ErrorKind::StepSizeTooSmall { h }
            };
            return self.fail(l, kind);
        }
        lane.after = After::Attempt;
        Go::Prepare
    }

    /// The rest of the step loop after an attempt.
    fn on_attempt(&mut self, l: usize) -> Go {
        let o = &self.solver.options;
        let fixed = o.fixed_step.is_some();
        let expo = self.solver.tableau.error_exponent();
        let t = self.w.t[l];
        let err_norm = self.w.err_norm[l];
        let lane = &mut self.lanes[l];
        let h = lane.h;
        if fixed {
            return match lane.outcome {
                Outcome::Singular => {
                    lane.stats.rejected += 1;
                    self.fail(l, ErrorKind::SingularMatrix { h })
                }
                Outcome::NonFinite => {
                    lane.stats.rejected += 1;
                    self.fail(l, ErrorKind::NonFiniteState { what: "state" })
                }
                Outcome::Ok => {
                    lane.stats.record_step(h, false);
                    let t_new = lane.t_new;
                    self.accept(l, t, h, t_new)
                }
            };
        }
        let err = match lane.outcome {
            Outcome::Ok => {
                lane.singular_in_a_row = 0;
                err_norm
            }
            Outcome::Singular => {
                lane.stats.rejected += 1;
                lane.singular_in_a_row += 1;
                if lane.singular_in_a_row > 5 {
                    return self.fail(l, ErrorKind::SingularMatrix { h });
                }
                lane.h *= 0.5;
                lane.ctl_rejected = true;
                return Go::StepTop;
            }
            Outcome::NonFinite => {
                lane.last_failure_non_finite = true;
                f64::INFINITY
            }
        };
        let previous = (lane.ctl_accepted > 0).then_some((lane.h_acc, lane.err_acc));
        let fac = step_factor(o, expo, err, h, previous);
        if err <= 1.0 {
            lane.h_acc = h;
            lane.err_acc = err.max(1e-2);
            lane.ctl_accepted += 1;
            lane.rejected_in_a_row = 0;
            let last = lane.last;
            let t_new = if last { lane.end } else { t + h };
            lane.t_new = t_new;
            lane.fac = fac;
            lane.stats.record_step(h, last);
            self.accept(l, t, h, t_new)
        } else {
            lane.stats.rejected += 1;
            lane.rejected_in_a_row += 1;
            lane.ctl_rejected = true;
            lane.h /= fac;
            Go::StepTop
        }
    }

    /// First half of `Run::accept`: dense output, or the wait for f(t_new, y_new).
    fn accept(&mut self, l: usize, t: f64, h: f64, t_new: f64) -> Go {
        let solver: &'a Rosenbrock = self.solver;
        let tab = &solver.tableau;
        let lane = &mut self.lanes[l];
        lane.stats.accepted += 1;
        lane.have_fsal = tab.fsal && self.stages == tab.stages;
        let i = lane.next_sample;
        let samples = self.system.sample_times(l);
        let wants_samples = i < samples.len() && samples[i] < t_new;
        if !wants_samples {
            return self.finish_accept(l, false);
        }
        match &tab.dense {
            DenseOutput::Stages { rows, h: coef } => {
                let w = &mut *self.w;
                if self.q_lane_wide {
                    // Many lanes want samples after this attempt: form q for all at once.
                    if !self.q_fresh {
                        for (r, q) in w.q.iter_mut().enumerate().take(*rows) {
                            *q = [[0.0; L]; N];
                            for (j, uj) in w.u.iter().enumerate().take(tab.stages) {
                                let c = coef[r][j];
                                if c != 0.0 {
                                    axpy(q, c, uj);
                                }
                            }
                        }
                        for q in w.q.iter_mut().skip(*rows) {
                            *q = [[0.0; L]; N];
                        }
                        self.q_fresh = true;
                    }
                } else {
                    for r in 0..3 {
                        let q = &mut w.q[r];
                        for k in 0..N {
                            q[k][l] = 0.0;
                        }
                        if r >= *rows {
                            continue;
                        }
                        for (j, uj) in w.u.iter().enumerate().take(tab.stages) {
                            let c = coef[r][j];
                            if c != 0.0 {
                                for k in 0..N {
                                    q[k][l] += c * uj[k][l];
                                }
                            }
                        }
                    }
                }
                self.emit_samples(l, t, h, t_new);
                self.finish_accept(l, false)
            }
            DenseOutput::Hermite => self.block(l, Wait::Hermite),
        }
    }

    /// Hermite dense output, with f(t_new, y_new) in `f_eval`.
    fn on_hermite(&mut self, l: usize) -> Go {
        self.lanes[l].stats.rhs_evals += 1;
        let t = self.w.t[l];
        let h = self.lanes[l].h;
        let t_new = self.lanes[l].t_new;
        let w = &mut *self.w;
        for k in 0..N {
            let delta = w.y_new[k][l] - w.y[k][l];
            w.q[0][k][l] = h * w.f0[k][l] - delta;
            w.q[1][k][l] = 2.0 * delta - h * w.f0[k][l] - h * w.f_eval[k][l];
            w.q[2][k][l] = 0.0;
        }
        self.emit_samples(l, t, h, t_new);
        self.finish_accept(l, true)
    }

    /// Feeds the observer every sample in [t, t_new) from the dense output of lane `l`.
    fn emit_samples(&mut self, l: usize, t: f64, h: f64, t_new: f64) {
        loop {
            let i = self.lanes[l].next_sample;
            let samples = self.system.sample_times(l);
            if !(i < samples.len() && samples[i] < t_new) {
                break;
            }
            let ts = samples[i];
            let th = (ts - t) / h;
            let th1 = 1.0 - th;
            let w = &*self.w;
            let out: [f64; N] = std::array::from_fn(|k| {
                th1 * w.y[k][l]
                    + th * (w.y_new[k][l]
                        + th1 * (w.q[0][k][l] + th * (w.q[1][k][l] + th * w.q[2][k][l])))
            });
            self.system.observe(l, ts, &out);
            self.lanes[l].next_sample += 1;
        }
    }

    /// Second half of `Run::accept`: moves the state.
    fn finish_accept(&mut self, l: usize, f_new_valid: bool) -> Go {
        let w = &mut *self.w;
        copy_lane(&mut w.y, &w.y_new, l);
        let lane = &mut self.lanes[l];
        if f_new_valid {
            copy_lane(&mut w.f0, &w.f_eval, l);
            lane.f0_valid = true;
        } else if lane.have_fsal {
            copy_lane(&mut w.f0, &w.f_stage, l);
            lane.f0_valid = true;
        } else {
            lane.f0_valid = false;
        }
        lane.jac_valid = false;
        Go::AfterAccept
    }

    /// After an accepted step: next step size, or the end of the piece.
    fn after_accept(&mut self, l: usize) -> Go {
        let h_max = self.solver.options.h_max;
        let fixed = self.solver.options.fixed_step.is_some();
        let lane = &mut self.lanes[l];
        self.w.t[l] = lane.t_new;
        if fixed {
            lane.piece_k += 1;
            return Go::StepTop;
        }
        if lane.last {
            return Go::PieceDone;
        }
        let h = lane.h;
        let mut h_new = (h / lane.fac).min(h_max);
        if lane.ctl_rejected {
            h_new = h_new.min(h);
        }
        lane.ctl_rejected = false;
        lane.h = h_new;
        Go::StepTop
    }

    /// One lane-wide f evaluation for every lane waiting for one.
    fn eval_phase(&mut self) {
        let waits: [Wait; L] = std::array::from_fn(|l| self.lanes[l].wait);
        let part: [bool; L] = std::array::from_fn(|l| waits[l].is_eval());
        let served = part.iter().filter(|&&p| p).count();
        self.report.rhs_calls += 1;
        self.report.rhs_lane_evals += served;
        let w = &mut *self.w;
        if waits.iter().all(|&x| x == Wait::F0) {
            // The usual case: f(t, y) in every lane, straight into f₀.
            self.system.rhs(&w.t, &w.y, &mut w.f0);
        } else {
            let mut first = L;
            for l in 0..L {
                match waits[l] {
                    Wait::F0 => {
                        w.t_eval[l] = w.t[l];
                        copy_lane(&mut w.y_eval, &w.y, l);
                    }
                    Wait::Probe => {
                        let h0 = self.lanes[l].h0;
                        w.t_eval[l] = w.t[l] + h0;
                        for k in 0..N {
                            w.y_eval[k][l] = w.y[k][l] + h0 * w.f0[k][l];
                        }
                    }
                    Wait::Hermite => {
                        w.t_eval[l] = self.lanes[l].t_new;
                        copy_lane(&mut w.y_eval, &w.y_new, l);
                    }
                    _ => continue,
                }
                first = first.min(l);
            }
            mirror(&mut w.t_eval, &mut w.y_eval, &part, first);
            self.system.rhs(&w.t_eval, &w.y_eval, &mut w.f_eval);
            for l in 0..L {
                if waits[l] == Wait::F0 {
                    copy_lane(&mut w.f0, &w.f_eval, l);
                }
            }
        }
        for l in 0..L {
            let go = match waits[l] {
                Wait::F0 => self.on_f0(l),
                Wait::Probe => self.on_probe(l),
                Wait::Hermite => self.on_hermite(l),
                _ => continue,
            };
            self.run_lane(l, go);
        }
    }

    /// J and ∂f/∂t for every lane waiting for them, with f for the lanes that need it
    /// too: one `derivatives` call if some lane needs f (lanes needing J and ∂f/∂t alone
    /// share it and ignore its f), else `jacobian` and `time_derivative`.
    fn jac_phase(&mut self) {
        let waits: [Wait; L] = std::array::from_fn(|l| self.lanes[l].wait);
        let part: [bool; L] = std::array::from_fn(|l| matches!(waits[l], Wait::Derivs | Wait::Jac));
        let with_f: [bool; L] = std::array::from_fn(|l| waits[l] == Wait::Derivs);
        let combined = with_f.iter().any(|&d| d);
        let autonomous = self.autonomous;
        if combined {
            let served = with_f.iter().filter(|&&d| d).count();
            self.report.derivatives_calls += 1;
            self.report.derivatives_lane_evals += served;
            self.report.rhs_lane_evals += served;
        } else {
            self.report.jacobian_calls += 1;
            if !autonomous {
                self.report.time_derivative_calls += 1;
            }
        }
        let w = &mut *self.w;
        if part.iter().all(|&p| p) {
            // The usual case: every lane at its own (t, y), straight into its storage
            // (f into f₀ only when every lane wants it). Zeroed here, and only here.
            w.jac = [[[0.0; L]; N]; N];
            if combined {
                w.ft = [[0.0; L]; N];
                if with_f.iter().all(|&d| d) {
                    self.system
                        .derivatives(&w.t, &w.y, &mut w.f0, &mut w.jac, &mut w.ft);
                } else {
                    self.system
                        .derivatives(&w.t, &w.y, &mut w.f_eval, &mut w.jac, &mut w.ft);
                    for l in 0..L {
                        if with_f[l] {
                            copy_lane(&mut w.f0, &w.f_eval, l);
                        }
                    }
                }
            } else {
                self.system.jacobian(&w.t, &w.y, &mut w.jac);
                if !autonomous {
                    w.ft = [[0.0; L]; N];
                    self.system.time_derivative(&w.t, &w.y, &mut w.ft);
                }
            }
        } else {
            // Lanes with a valid J keep it: evaluate into scratch, copy the participants.
            let first = part.iter().position(|&p| p).expect("a lane waits");
            w.t_eval = w.t;
            w.y_eval = w.y;
            mirror(&mut w.t_eval, &mut w.y_eval, &part, first);
            w.jac_tmp = [[[0.0; L]; N]; N];
            w.ft_tmp = [[0.0; L]; N];
            if combined {
                self.system.derivatives(
                    &w.t_eval,
                    &w.y_eval,
                    &mut w.f_eval,
                    &mut w.jac_tmp,
                    &mut w.ft_tmp,
                );
            } else {
                self.system.jacobian(&w.t_eval, &w.y_eval, &mut w.jac_tmp);
                if !autonomous {
                    self.system
                        .time_derivative(&w.t_eval, &w.y_eval, &mut w.ft_tmp);
                }
            }
            for (dst, src) in w.jac.iter_mut().zip(&w.jac_tmp) {
                select_lanes(dst, src, &part);
            }
            select_lanes(&mut w.ft, &w.ft_tmp, &part);
            select_lanes(&mut w.f0, &w.f_eval, &with_f);
        }
        let mut jac_finite = [true; L];
        for col in &w.jac {
            jac_finite = and_finite(jac_finite, col);
        }
        w.jac_finite = jac_finite;
        w.ft_finite = and_finite([true; L], &w.ft);
        for l in 0..L {
            let go = match waits[l] {
                Wait::Derivs => self.on_derivs(l),
                Wait::Jac => self.on_jac(l),
                _ => continue,
            };
            self.run_lane(l, go);
        }
    }

    /// A step attempt in every lane waiting for one (as `Run::attempt` and
    /// `Run::error_norm`), each with its own h.
    fn attempt_phase(&mut self) {
        let solver: &'a Rosenbrock = self.solver;
        let tab = &solver.tableau;
        let same_point = &solver.same_point;
        let stages = self.stages;
        let part: [bool; L] = std::array::from_fn(|l| self.lanes[l].wait == Wait::Attempt);
        let fixed = self.solver.options.fixed_step.is_some();
        let use_ft = !self.autonomous;
        self.report.attempts += 1;
        let w = &mut *self.w;
        let mut shift = [1.0; L];
        for l in 0..L {
            if part[l] {
                let h = self.lanes[l].h;
                w.h[l] = h;
                shift[l] = 1.0 / (h * tab.gamma);
                self.lanes[l].stats.lu_factorizations += 1;
            } else {
                w.h[l] = 1.0;
            }
        }
        let singular = w
            .lin
            .factor(&w.jac, &shift, &part, &mut self.report.dense_factorizations);
        let ok: [bool; L] = std::array::from_fn(|l| part[l] && !singular[l]);
        if let Some(first) = ok.iter().position(|&o| o) {
            let h = w.h;
            let mut evals = 0;
            for i in 0..stages {
                if i > 0 && !same_point[i] {
                    w.y_stage = w.y;
                    for j in 0..i {
                        let a = tab.a[i][j];
                        if a != 0.0 {
                            axpy(&mut w.y_stage, a, &w.u[j]);
                        }
                    }
                    for l in 0..L {
                        w.t_stage[l] = w.t[l] + tab.c[i] * h[l];
                    }
                    mirror(&mut w.t_stage, &mut w.y_stage, &ok, first);
                    self.system.rhs(&w.t_stage, &w.y_stage, &mut w.f_stage);
                    evals += 1;
                }
                let (done, rest) = w.u.split_at_mut(i);
                let ui = &mut rest[0];
                *ui = if i == 0 { w.f0 } else { w.f_stage };
                for (j, uj) in done.iter().enumerate() {
                    let cm = tab.c_mat[i][j];
                    if cm == 0.0 {
                        continue;
                    }
                    let c: [f64; L] = std::array::from_fn(|l| cm / h[l]);
                    if c.iter().all(|&c| c != 0.0) {
                        axpy_lanes(ui, &c, uj);
                    } else {
                        // The scalar code skips the update where cm / h is zero (h so
                        // long that it underflows).
                        axpy_lanes_nonzero(ui, &c, uj);
                    }
                }
                if use_ft && tab.d[i] != 0.0 {
                    let hd: [f64; L] = std::array::from_fn(|l| h[l] * tab.d[i]);
                    axpy_lanes(ui, &hd, &w.ft);
                }
                w.lin.solve(&w.jac, ui, &ok);
            }
            if tab.fsal && stages == tab.stages {
                w.y_new = w.y_stage;
            } else {
                w.y_new = w.y;
                for j in 0..stages {
                    let m = tab.m[j];
                    if m != 0.0 {
                        axpy(&mut w.y_new, m, &w.u[j]);
                    }
                }
            }
            self.report.rhs_calls += evals;
            let served = ok.iter().filter(|&&o| o).count();
            self.report.rhs_lane_evals += evals * served;
            if !fixed {
                // Run::error_norm and weighted_rms, lane-wide.
                w.err = [[0.0; L]; N];
                for j in 0..tab.stages {
                    let e = tab.e[j];
                    if e != 0.0 {
                        axpy(&mut w.err, e, &w.u[j]);
                    }
                }
                let mut sum = [0.0; L];
                for k in 0..N {
                    let (atol, rtol) = (self.atol[k], self.rtol[k]);
                    for l in 0..L {
                        let sk = atol + rtol * w.y[k][l].abs().max(w.y_new[k][l].abs());
                        let r = w.err[k][l] / sk;
                        sum[l] += r * r;
                    }
                }
                for l in 0..L {
                    let norm = (sum[l] / N as f64).sqrt();
                    w.err_norm[l] = if norm.is_finite() {
                        norm
                    } else {
                        f64::INFINITY
                    };
                }
            }
            for l in 0..L {
                if ok[l] {
                    let lane = &mut self.lanes[l];
                    lane.stats.rhs_evals += evals;
                    lane.stats.linear_solves += stages;
                    lane.outcome = if all_finite(&w.y_new, l) {
                        Outcome::Ok
                    } else {
                        Outcome::NonFinite
                    };
                }
            }
        }
        for l in 0..L {
            if part[l] && singular[l] {
                self.lanes[l].outcome = Outcome::Singular;
            }
        }
        self.q_fresh = false;
        if matches!(tab.dense, DenseOutput::Stages { .. }) {
            // Lanes that will want samples if their step is accepted.
            let mut wanting = 0;
            for l in 0..L {
                if ok[l] {
                    let lane = &self.lanes[l];
                    let t_new = if fixed {
                        lane.t_new
                    } else if lane.last {
                        lane.end
                    } else {
                        self.w.t[l] + lane.h
                    };
                    let samples = self.system.sample_times(l);
                    let i = lane.next_sample;
                    wanting += usize::from(i < samples.len() && samples[i] < t_new);
                }
            }
            self.q_lane_wide = 2 * wanting >= L && L > 1;
        }
        for l in 0..L {
            if part[l] {
                let go = self.on_attempt(l);
                self.run_lane(l, go);
            }
        }
    }
}
