//! Work–precision against an established solver: this project's Rosenbrock methods
//! (Rodas5P, Rodas4, Rosenbrock23) and diffsol's BDF, TR-BDF2 and ESDIRK34 (with our exact
//! Jacobian) and Tsit45 (explicit), on HIRES and on one throw of the bundled arm; plus
//! classical RK4 at fixed steps on the throw; then a batch of varied throws (the measure
//! of the throughput targets: the worst throw of the batch, not the optimum). See
//! docs/performance.md, "Against an established solver".
//!
//! ```text
//! cargo run --release --features compare --example work_precision_arm
//! cargo run --release --features compare --example work_precision_arm -- varied [N]   # the batch only
//! ```
//!
//! Every time is the best of repeated runs (at least `MIN_RUNS`, and at least
//! `MIN_SECONDS` of running), as in `rosenbrock/examples/work_precision.rs`: on a shared
//! machine the fastest run is the one least disturbed by other work.
//!
//! The diffsol side uses diffsol as its users do: an `OdeBuilder` with `rhs_implicit`
//! (f and the action of the Jacobian, v ↦ J v), `NalgebraMat` and `NalgebraLU`, and
//! `step` / `set_stop_time` / `interpolate_inplace`. The throw is integrated piece by piece:
//! one problem per throw, whose closures read the current piece's muscle phases; at each
//! breakpoint of the schedule the CC resets are applied (what `ArmSystem::enter_piece` does
//! for our integrator), the problem's `t0` and initial state set, and a new solver created
//! from them. The 1 ms samples come from diffsol's interpolation. Release and range are
//! then computed by `runtime::simulate::throw::judge`, the code `simulate` ends with.
//!
//! diffsol assembles its Newton matrix from J v products, one per column. The closure
//! given to it evaluates our generated ∂f/∂y and multiplies; [`JacMode::Cached`] (the
//! default) keeps the last J and reuses it while (piece, t, y) is unchanged, so one
//! assembly costs one Jacobian evaluation, as for our integrator. [`JacMode::PerProduct`]
//! re-evaluates J for every product (the naive closure) and is measured too, to show what
//! that costs.

// The bench (benches/solvers.rs) includes this file as a module and uses part of it.
#![allow(dead_code)]

use std::cell::{Cell, RefCell};
use std::time::Instant;

use diffsol::{
    NalgebraLU, NalgebraMat, NalgebraVec, OdeBuilder, OdeEquations, OdeSolverMethod,
    OdeSolverStopReason, Op,
};
use model_spec::Model;
use rosenbrock::{problems, Method, Options, Rosenbrock, System};
use runtime::model::dynamics::{initial_state, ArmSystem};
use runtime::model::generated::arm::{Arm, DIM, N_MUSCLES};
use runtime::model::schedule::{model_pieces, MusclePhase};
use runtime::simulate::throw::{judge, sample_times, simulate, Detail, Throw, Trajectory};

type M = NalgebraMat<f64>;
type LS = NalgebraLU<f64>;

/// Runs of each configuration: at least this many...
pub const MIN_RUNS: usize = 5;
/// ... and at least this long in total (s).
pub const MIN_SECONDS: f64 = 0.4;

// ---------------------------------------------------------------------------------------
// The methods.

/// A method of either crate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Solver {
    /// This project's Rosenbrock integrator.
    Ours(Method),
    /// The same, 8 throws at a time in SIMD lanes (`runtime::simulate::lanes`, what `batch`
    /// runs); timed over `LANE_THROWS` copies of the throw, reported per throw.
    OursLanes(Method),
    /// A diffsol method.
    Diffsol(DsMethod, JacMode),
    /// Classical RK4, fixed step (h given as the "tolerance").
    Rk4,
}

/// diffsol's methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DsMethod {
    Bdf,
    TrBdf2,
    Esdirk34,
    Tsit45,
}

/// How the J v closure given to diffsol gets J.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JacMode {
    /// Evaluate J once per (t, y) and reuse it for the products at that point.
    Cached,
    /// Evaluate J for every product.
    PerProduct,
}

impl Solver {
    pub fn name(&self) -> String {
        match self {
            Solver::Ours(m) => format!("ours {}", m.tableau().name),
            Solver::OursLanes(m) => format!(
                "ours {}, {} SIMD lanes",
                m.tableau().name,
                runtime::simulate::lanes::LANES
            ),
            Solver::Diffsol(m, j) => {
                let base = match m {
                    DsMethod::Bdf => "diffsol BDF",
                    DsMethod::TrBdf2 => "diffsol TR-BDF2",
                    DsMethod::Esdirk34 => "diffsol ESDIRK34",
                    DsMethod::Tsit45 => "diffsol Tsit45",
                };
                match (m, j) {
                    (DsMethod::Tsit45, _) | (_, JacMode::Cached) => base.to_string(),
                    (_, JacMode::PerProduct) => format!("{base} (J per J·v)"),
                }
            }
            Solver::Rk4 => "RK4 fixed step".to_string(),
        }
    }
}

/// The methods compared at every tolerance.
pub const OURS: [Method; 3] = [Method::Rodas5P, Method::Rodas4, Method::Rosenbrock23];
pub const THEIRS: [DsMethod; 4] = [
    DsMethod::Bdf,
    DsMethod::TrBdf2,
    DsMethod::Esdirk34,
    DsMethod::Tsit45,
];

/// Work counters of one solve (summed over pieces).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    pub steps: usize,
    pub rejected: usize,
    pub rhs_evals: usize,
    pub jacobians: usize,
    pub lu: usize,
}

impl std::ops::AddAssign for Work {
    fn add_assign(&mut self, o: Work) {
        self.steps += o.steps;
        self.rejected += o.rejected;
        self.rhs_evals += o.rhs_evals;
        self.jacobians += o.jacobians;
        self.lu += o.lu;
    }
}

// ---------------------------------------------------------------------------------------
// diffsol driver, for any system given as closures on slices.

/// The J v closure diffsol wants, from a function that fills the full column-major J.
///
/// `epoch` names the regime (the piece of a throw): a J cached in another epoch is never
/// reused, even at the same (t, y).
pub fn jac_action<'f>(
    n: usize,
    mode: JacMode,
    jac: impl Fn(f64, &[f64], &mut [f64]) + 'f,
    epoch: &'f Cell<usize>,
    evals: &'f Cell<usize>,
) -> impl Fn(&[f64], &[f64], f64, &[f64], &mut [f64]) + 'f {
    // Epoch and (t, y) of the cached J, and J.
    let cache = RefCell::new((usize::MAX, f64::NAN, vec![f64::NAN; n], vec![0.0; n * n]));
    move |x, _p, t, v, y| {
        let mut c = cache.borrow_mut();
        let (ce, ct, cx, j) = &mut *c;
        if mode == JacMode::PerProduct || *ce != epoch.get() || *ct != t || cx.as_slice() != x {
            j.fill(0.0);
            jac(t, x, j);
            evals.set(evals.get() + 1);
            *ce = epoch.get();
            *ct = t;
            cx.copy_from_slice(x);
        }
        y.fill(0.0);
        for (col, &vj) in v.iter().enumerate() {
            if vj != 0.0 {
                let jc = &j[col * n..(col + 1) * n];
                for i in 0..n {
                    y[i] += jc[i] * vj;
                }
            }
        }
    }
}

/// Steps `s` to `t1` (its stop time), appending the interpolated state at every time in
/// `samples` (all inside the interval) to `out`; leaves the final state in `y`.
fn drive<'a, Eqn, S>(
    mut s: S,
    t1: f64,
    samples: &[f64],
    out: &mut Vec<f64>,
    y: &mut [f64],
) -> Result<Work, diffsol::DiffsolError>
where
    Eqn: OdeEquations<T = f64, V = NalgebraVec<f64>> + 'a,
    S: OdeSolverMethod<'a, Eqn>,
{
    s.set_stop_time(t1)?;
    let n = y.len();
    let mut buf = s.state().y.clone();
    let mut k = 0;
    loop {
        let reason = s.step()?;
        let t = s.state().t;
        while k < samples.len() && samples[k] <= t {
            s.interpolate_inplace(samples[k], &mut buf)?;
            out.extend((0..n).map(|i| buf[i]));
            k += 1;
        }
        if reason == OdeSolverStopReason::TstopReached {
            break;
        }
    }
    let st = s.state();
    for (i, v) in y.iter_mut().enumerate() {
        *v = st.y[i];
    }
    let stats = s.get_statistics();
    Ok(Work {
        steps: stats.number_of_steps,
        rejected: stats.number_of_error_test_failures + stats.number_of_nonlinear_solver_fails,
        lu: stats.number_of_linear_solver_setups,
        ..Work::default()
    })
}

/// Creates the `$method` solver for `$problem` (from its `t0` and `init`), steps it to
/// `$t1` with [`drive`] and returns the work, or the error as text.
macro_rules! solve_with {
    ($method:expr, $problem:expr, $t1:expr, $samples:expr, $out:expr, $y:expr) => {{
        let e = |e: diffsol::DiffsolError| e.to_string();
        let p = &$problem;
        match $method {
            DsMethod::Bdf => drive(p.bdf::<LS>().map_err(e)?, $t1, $samples, $out, $y),
            DsMethod::TrBdf2 => drive(p.tr_bdf2::<LS>().map_err(e)?, $t1, $samples, $out, $y),
            DsMethod::Esdirk34 => drive(p.esdirk34::<LS>().map_err(e)?, $t1, $samples, $out, $y),
            DsMethod::Tsit45 => drive(p.tsit45().map_err(e)?, $t1, $samples, $out, $y),
        }
        .map_err(e)
    }};
}

// ---------------------------------------------------------------------------------------
// The throw with diffsol.

/// One throw of `model` (its own schedule) integrated with diffsol, judged by
/// `runtime::simulate::throw::judge`. Tolerances as the CLI's: atol = rtol / 100.
///
/// One problem is built; its closures read the phases of the current piece. At each
/// piece start the resets are applied, the problem's `t0` and initial state set, and a
/// new solver created (so it starts afresh: order 1 for BDF, a new initial step).
pub fn diffsol_throw(
    model: &Model,
    arm: &Arm,
    method: DsMethod,
    mode: JacMode,
    rtol: f64,
) -> Result<(Throw, Work), String> {
    let pieces = model_pieces(model, &model.schedule);
    let times = sample_times(model, 1);
    let mut system = ArmSystem::new(model, arm.clone(), pieces);
    let mut y = initial_state(model);
    let mut states = Vec::with_capacity(times.len() * DIM);
    let mut work = Work::default();

    let phases = RefCell::new([MusclePhase::PASSIVE; N_MUSCLES]);
    let y0 = RefCell::new(y.clone());
    let epoch = Cell::new(0usize);
    let jac_evals = Cell::new(0usize);
    let rhs = |x: &[f64], _p: &[f64], t: f64, dy: &mut [f64]| {
        arm.rhs(
            t,
            x.try_into().unwrap(),
            &phases.borrow(),
            dy.try_into().unwrap(),
        )
    };
    let jac = jac_action(
        DIM,
        mode,
        |t, x, j| {
            arm.jacobian(
                t,
                x.try_into().unwrap(),
                &phases.borrow(),
                j.try_into().unwrap(),
            )
        },
        &epoch,
        &jac_evals,
    );
    let mut problem = OdeBuilder::<M>::new()
        .rtol(rtol)
        .atol([rtol * 1e-2])
        .rhs_implicit(rhs, jac)
        .init(|_p, _t, v: &mut [f64]| v.copy_from_slice(&y0.borrow()), DIM)
        .build()
        .map_err(|e| e.to_string())?;
    problem.ode_options.max_number_timesteps = 2_000_000;

    let mut k = 0;
    for i in 0..system.pieces().len() {
        let (start, end) = (system.pieces()[i].start_s, system.pieces()[i].end_s);
        // The CC resets and the phases of this piece, as our integrator gets them.
        system.enter_piece(start, &mut y);
        phases.borrow_mut().copy_from_slice(system.phases());
        epoch.set(i);
        y0.borrow_mut().copy_from_slice(&y);
        problem.t0 = start;
        // A sample at the start of a piece sees the state after the resets.
        while k < times.len() && times[k] <= start {
            states.extend_from_slice(&y);
            k += 1;
        }
        let first = k;
        while k < times.len() && times[k] < end {
            k += 1;
        }
        work += solve_with!(method, problem, end, &times[first..k], &mut states, &mut y)
            .map_err(|e| format!("piece {i} [{start:.4}, {end:.4}] s: {e}"))?;
    }
    // Samples at the end of the throw: the final state.
    while k < times.len() {
        states.extend_from_slice(&y);
        k += 1;
    }
    work.rhs_evals = problem.eqn().rhs().statistics().number_of_calls;
    work.jacobians = jac_evals.get();
    let traj = Trajectory {
        dim: DIM,
        times_s: times,
        states,
        pieces: Vec::new(),
    };
    let throw =
        judge(model, &system.dynamics, system.pieces(), &traj, 1).map_err(|e| e.to_string())?;
    Ok((throw, work))
}

/// Throws per timing of the lane engine.
pub const LANE_THROWS: usize = 64;

/// `LANE_THROWS` copies of the throw in SIMD lanes; the first one's result.
pub fn our_lane_throws(model: &Model, method: Method, rtol: f64) -> Result<Throw, String> {
    let solver = Rosenbrock::new(method, Options::with_rtol(rtol));
    let copies: Vec<&Model> = vec![model; LANE_THROWS];
    let mut all = runtime::simulate::lanes::simulate_many(&copies, &solver);
    all.swap_remove(0).map_err(|e| e.to_string())
}

/// One throw with our integrator: exactly what `throwsim throw --method M --rtol R` runs.
pub fn our_throw(model: &Model, arm: &Arm, method: Method, rtol: f64) -> Result<Throw, String> {
    let solver = Rosenbrock::new(method, Options::with_rtol(rtol));
    simulate(
        model,
        arm.clone(),
        &model.schedule,
        &solver,
        Detail::Summary,
    )
    .map_err(|e| e.to_string())
}

// ---------------------------------------------------------------------------------------
// Classical RK4, fixed step, on the same pieces.

/// f of a system at (t, y) into `dy`.
fn f<S: System, const N: usize>(s: &S, t: f64, y: &[f64; N]) -> [f64; N] {
    let mut dy = [0.0; N];
    s.rhs(t, y, &mut dy);
    dy
}

/// Classical RK4 with fixed steps of at most `h` (each piece in ceil(len/h) equal steps,
/// as our `Options::fixed`), samples by cubic Hermite interpolation (4th order, like the
/// method). Returns the number of f evaluations.
pub fn rk4<S: System, const N: usize>(
    s: &mut S,
    t0: f64,
    y: &mut [f64; N],
    t_end: f64,
    h: f64,
    samples: &[f64],
    mut observer: impl FnMut(&[f64]),
) -> Result<usize, String> {
    let mut evals = 0;
    let mut k = 0;
    let mut t = t0;
    s.enter_piece(t, y);
    loop {
        let end = s
            .breakpoints()
            .iter()
            .copied()
            .find(|&b| b > t && b < t_end)
            .unwrap_or(t_end);
        let start = t;
        let len = end - start;
        let steps = ((len / h) * (1.0 - 4.0 * f64::EPSILON)).ceil().max(1.0) as usize;
        let mut f0 = f(s, t, y);
        evals += 1;
        for i in 0..steps {
            let t_new = if i + 1 == steps {
                end
            } else {
                start + len * (i + 1) as f64 / steps as f64
            };
            let hh = t_new - t;
            let stage = |c: f64, k: &[f64; N]| -> [f64; N] {
                std::array::from_fn(|j| y[j] + c * hh * k[j])
            };
            let k1 = f0;
            let k2 = f(s, t + 0.5 * hh, &stage(0.5, &k1));
            let k3 = f(s, t + 0.5 * hh, &stage(0.5, &k2));
            let k4 = f(s, t_new, &stage(1.0, &k3));
            let y_new: [f64; N] =
                std::array::from_fn(|j| y[j] + hh / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]));
            if !y_new.iter().all(|v| v.is_finite()) {
                return Err(format!(
                    "RK4 with h = {h:e}: non-finite state at t = {t:.6} s"
                ));
            }
            let f1 = f(s, t_new, &y_new);
            evals += 4;
            while k < samples.len() && samples[k] < t_new {
                let th = (samples[k] - t) / hh;
                let (h00, h10, h01, h11) = (
                    (1.0 + 2.0 * th) * (1.0 - th) * (1.0 - th),
                    th * (1.0 - th) * (1.0 - th),
                    th * th * (3.0 - 2.0 * th),
                    th * th * (th - 1.0),
                );
                let ys: [f64; N] = std::array::from_fn(|j| {
                    h00 * y[j] + hh * h10 * k1[j] + h01 * y_new[j] + hh * h11 * f1[j]
                });
                observer(&ys);
                k += 1;
            }
            *y = y_new;
            f0 = f1;
            t = t_new;
        }
        t = end;
        if end >= t_end {
            break;
        }
        s.enter_piece(t, y);
    }
    while k < samples.len() && samples[k] <= t_end {
        observer(y);
        k += 1;
    }
    Ok(evals)
}

/// One throw with RK4 at fixed step `h`, judged by `judge`.
pub fn rk4_throw(model: &Model, arm: &Arm, h: f64) -> Result<(Throw, Work), String> {
    let times = sample_times(model, 1);
    let mut system = ArmSystem::new(model, arm.clone(), model_pieces(model, &model.schedule));
    let mut y: [f64; DIM] = initial_state(model).try_into().unwrap();
    let mut states = Vec::with_capacity(times.len() * DIM);
    let evals = rk4(&mut system, 0.0, &mut y, model.end_time_s, h, &times, |y| {
        states.extend_from_slice(y)
    })?;
    let traj = Trajectory {
        dim: DIM,
        times_s: times,
        states,
        pieces: Vec::new(),
    };
    let work = Work {
        rhs_evals: evals,
        steps: evals / 4,
        ..Work::default()
    };
    let throw =
        judge(model, &system.dynamics, system.pieces(), &traj, 1).map_err(|e| e.to_string())?;
    Ok((throw, work))
}

// ---------------------------------------------------------------------------------------
// Timing.

/// Shortest wall time (s) of `run` over at least `MIN_RUNS` runs and `MIN_SECONDS`; also
/// the last result. Stops early (one run) if a single run exceeds `max_single`.
pub fn time<T>(mut run: impl FnMut() -> T, max_single: f64) -> (f64, T) {
    let mut times = Vec::new();
    let begin = Instant::now();
    let mut last;
    loop {
        let start = Instant::now();
        last = run();
        times.push(start.elapsed().as_secs_f64());
        let total = begin.elapsed().as_secs_f64();
        if times[0] > max_single || (times.len() >= MIN_RUNS && total >= MIN_SECONDS) {
            break;
        }
    }
    (times.iter().copied().fold(f64::INFINITY, f64::min), last)
}

/// One row of a work-precision table.
#[derive(Clone, Debug)]
pub struct Row {
    pub solver: Solver,
    /// rtol, or h for fixed-step RK4.
    pub tol: f64,
    /// Error (range error in m for the arm; max relative error at t_end for HIRES), or
    /// the failure.
    pub result: Result<f64, String>,
    /// Best wall time of one solve (s).
    pub seconds: f64,
    pub work: Work,
}

/// The second-order methods, left out at the tightest tolerances (they take too long there
/// to be of interest).
fn low_order(s: Solver) -> bool {
    matches!(
        s,
        Solver::Diffsol(DsMethod::TrBdf2, _) | Solver::Ours(Method::Rosenbrock23)
    )
}

/// Work of one of our solves from its stats.
fn our_work(w: &runtime::simulate::throw::Work) -> Work {
    Work {
        steps: w.steps_accepted + w.steps_rejected,
        rejected: w.steps_rejected,
        rhs_evals: w.rhs_evals,
        jacobians: w.jacobian_evals,
        lu: w.lu_factorizations,
    }
}

// ---------------------------------------------------------------------------------------
// HIRES.

/// max_i |y_i − ref_i| / |ref_i| at t_end.
fn hires_error(y: &[f64], p: &problems::Problem<problems::Hires>) -> f64 {
    y.iter()
        .zip(&p.y_end)
        .map(|(g, e)| ((g - e) / e).abs())
        .fold(0.0, f64::max)
}

/// HIRES with one of our methods (heap path, as `integrate`), atol = 1e-4 rtol.
pub fn hires_ours(method: Method, rtol: f64) -> Result<(Vec<f64>, Work), String> {
    let mut p = problems::hires();
    let solver = Rosenbrock::new(method, Options::tolerances(rtol, rtol * 1e-4));
    let mut y = p.y0.clone();
    let st = solver
        .integrate(&mut p.system, p.t0, &mut y, p.t_end, &[], |_, _| {})
        .map_err(|e| e.to_string())?;
    Ok((
        y,
        Work {
            steps: st.accepted + st.rejected,
            rejected: st.rejected,
            rhs_evals: st.rhs_evals,
            jacobians: st.jacobian_evals,
            lu: st.lu_factorizations,
        },
    ))
}

/// HIRES with a diffsol method, atol = 1e-4 rtol.
pub fn hires_diffsol(
    method: DsMethod,
    mode: JacMode,
    rtol: f64,
) -> Result<(Vec<f64>, Work), String> {
    let p = problems::hires();
    let sys = p.system.clone();
    let mut y = p.y0.clone();
    let (epoch, evals) = (Cell::new(0), Cell::new(0));
    let jac = jac_action(8, mode, |t, x, j| sys.jacobian(t, x, j), &epoch, &evals);
    let mut problem = OdeBuilder::<M>::new()
        .t0(p.t0)
        .rtol(rtol)
        .atol([rtol * 1e-4])
        .rhs_implicit(|x, _p, t, dy| sys.rhs(t, x, dy), jac)
        .init(|_p, _t, v: &mut [f64]| v.copy_from_slice(&p.y0), p.y0.len())
        .build()
        .map_err(|e| e.to_string())?;
    problem.ode_options.max_number_timesteps = 2_000_000;
    let mut work = solve_with!(method, problem, p.t_end, &[], &mut Vec::new(), &mut y)?;
    work.rhs_evals = problem.eqn().rhs().statistics().number_of_calls;
    work.jacobians = evals.get();
    Ok((y, work))
}

fn hires_table(tolerances: &[f64]) -> Vec<Row> {
    let p = problems::hires();
    let mut rows = Vec::new();
    let mut solvers: Vec<Solver> = OURS.iter().map(|&m| Solver::Ours(m)).collect();
    solvers.extend(THEIRS.iter().map(|&m| Solver::Diffsol(m, JacMode::Cached)));
    for solver in solvers {
        for &rtol in tolerances {
            if low_order(solver) && rtol < 1e-10 {
                continue;
            }
            let (seconds, r) = time(
                || match solver {
                    Solver::Ours(m) => hires_ours(m, rtol),
                    Solver::Diffsol(m, j) => hires_diffsol(m, j, rtol),
                    Solver::OursLanes(_) | Solver::Rk4 => unreachable!("the arm only"),
                },
                2.0,
            );
            let (result, work) = match r {
                Ok((y, w)) => (Ok(hires_error(&y, &p)), w),
                Err(e) => (Err(e), Work::default()),
            };
            rows.push(Row {
                solver,
                tol: rtol,
                result,
                seconds,
                work,
            });
        }
    }
    rows
}

// ---------------------------------------------------------------------------------------
// Printing.

fn print_rows(rows: &[Row], err_label: &str, time_label: &str, time_of: impl Fn(f64) -> String) {
    println!(
        "| method | tol | {err_label} | {time_label} | steps | rejected | f evals | J evals | LU |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        match &r.result {
            Ok(err) => println!(
                "| {} | {:e} | {:.2e} | {} | {} | {} | {} | {} | {} |",
                r.solver.name(),
                r.tol,
                err,
                time_of(r.seconds),
                r.work.steps,
                r.work.rejected,
                r.work.rhs_evals,
                r.work.jacobians,
                r.work.lu
            ),
            Err(e) => println!(
                "| {} | {:e} | failed: {} | {} | | | | | |",
                r.solver.name(),
                r.tol,
                e.replace('|', "/"),
                time_of(r.seconds)
            ),
        }
    }
}

/// Per method, the cheapest time at which the error is ≤ `target` at that tolerance and
/// at every tighter one that was run (so a lucky loose tolerance does not count).
pub fn time_to_reach(rows: &[Row], solver: Solver, target: f64) -> Option<(f64, f64)> {
    let mut mine: Vec<&Row> = rows.iter().filter(|r| r.solver == solver).collect();
    // Tightest first.
    mine.sort_by(|a, b| a.tol.total_cmp(&b.tol));
    let mut best = None;
    for r in mine {
        match r.result {
            Ok(e) if e <= target => {
                best = match best {
                    Some((s, _)) if s <= r.seconds => best,
                    _ => Some((r.seconds, r.tol)),
                };
            }
            _ => break,
        }
    }
    best
}

fn print_matched(rows: &[Row], solvers: &[Solver], targets: &[f64], unit: &str, per_second: bool) {
    print!("| method |");
    for t in targets {
        print!(" ≤ {t:.0e} {unit} |");
    }
    println!();
    print!("|---|");
    for _ in targets {
        print!("---:|");
    }
    println!();
    for s in solvers {
        print!("| {} |", s.name());
        for &t in targets {
            match time_to_reach(rows, *s, t) {
                Some((sec, tol)) if per_second => print!(" {:.0} /s (tol {tol:e}) |", 1.0 / sec),
                Some((sec, tol)) => print!(" {:.3} ms (tol {tol:e}) |", sec * 1e3),
                None => print!(" — |"),
            }
        }
        println!();
    }
}

fn print_ratios(rows: &[Row], ours: &[Solver], targets: &[f64], unit: &str) {
    let theirs: Vec<Solver> = rows
        .iter()
        .map(|r| r.solver)
        .filter(|s| matches!(s, Solver::Diffsol(..) | Solver::Rk4))
        .fold(Vec::new(), |mut v, s| {
            if !v.contains(&s) {
                v.push(s);
            }
            v
        });
    println!(
        "Ours ÷ theirs in speed (their time / our time, > 1: ours faster) at matched error:\n"
    );
    print!("| ours | theirs |");
    for t in targets {
        print!(" ≤ {t:.0e} {unit} |");
    }
    println!();
    print!("|---|---|");
    for _ in targets {
        print!("---:|");
    }
    println!();
    for o in ours {
        for th in &theirs {
            print!("| {} | {} |", o.name(), th.name());
            for &t in targets {
                match (time_to_reach(rows, *o, t), time_to_reach(rows, *th, t)) {
                    (Some((a, _)), Some((b, _))) => print!(" {:.2} |", b / a),
                    (Some(_), None) => print!(" only ours |"),
                    (None, Some(_)) => print!(" only theirs |"),
                    (None, None) => print!(" — |"),
                }
            }
            println!();
        }
    }
}

// ---------------------------------------------------------------------------------------
// Varied throws: the measure of the throughput targets.

/// Throws of the varied batch: the thesis optimum with every onset and offset moved by
/// up to ±20 ms, as `throwsim bench` makes them (`study::batch::varied`, fixed seed).
pub const VARIED_THROWS: usize = 64;

/// The worst range error (m) of a batch's throws against `reference`, in order, and the
/// mean work per throw; or the first failure.
fn worst_over(
    throws: impl Iterator<Item = Result<(Throw, Work), String>>,
    reference: &[f64],
) -> Result<(f64, Work), String> {
    let mut worst: f64 = 0.0;
    let mut sum = Work::default();
    for (i, (thrown, r)) in throws.zip(reference).enumerate() {
        let (t, w) = thrown.map_err(|e| format!("throw {i}: {e}"))?;
        worst = worst.max((t.range_m - r).abs());
        sum += w;
    }
    let n = reference.len();
    let mean = Work {
        steps: sum.steps / n,
        rejected: sum.rejected / n,
        rhs_evals: sum.rhs_evals / n,
        jacobians: sum.jacobians / n,
        lu: sum.lu / n,
    };
    Ok((worst, mean))
}

/// One of our throws with its work, as the rows want it.
fn with_work(t: Throw) -> (Throw, Work) {
    let w = our_work(&t.work);
    (t, w)
}

/// The work-precision rows of the varied batch: time per throw (best of the timed runs of
/// the whole batch, divided by its size), worst range error over the batch.
fn varied_rows(model: &Model, arm: &Arm, n: usize, solvers: &[Solver], tols: &[f64]) -> Vec<Row> {
    let models = runtime::study::batch::varied(model, n, runtime::study::batch::VARIED_JITTER_S);
    let refs: Vec<&Model> = models.iter().collect();
    let reference: Vec<f64> = models
        .iter()
        .map(|m| {
            our_throw(m, arm, Method::Rodas5P, 1e-12)
                .expect("reference throw")
                .range_m
        })
        .collect();
    let mut rows = Vec::new();
    for &s in solvers {
        for &rtol in tols {
            let (seconds, r) = time(
                || match s {
                    Solver::Ours(m) => worst_over(
                        models
                            .iter()
                            .map(|x| our_throw(x, arm, m, rtol).map(with_work)),
                        &reference,
                    ),
                    Solver::OursLanes(m) => {
                        let solver = Rosenbrock::new(m, Options::with_rtol(rtol));
                        let all = runtime::simulate::lanes::simulate_many(&refs, &solver);
                        worst_over(
                            all.into_iter()
                                .map(|t| t.map(with_work).map_err(|e| e.to_string())),
                            &reference,
                        )
                    }
                    Solver::Diffsol(m, j) => worst_over(
                        models.iter().map(|x| diffsol_throw(x, arm, m, j, rtol)),
                        &reference,
                    ),
                    Solver::Rk4 => unreachable!("not run on the batch"),
                },
                30.0,
            );
            let (result, work) = match r {
                Ok((worst, w)) => (Ok(worst), w),
                Err(e) => (Err(e), Work::default()),
            };
            rows.push(Row {
                solver: s,
                tol: rtol,
                result,
                seconds: seconds / n as f64,
                work,
            });
        }
    }
    rows
}

/// The varied batch against diffsol: what the issue's "≥ 3× the best diffsol
/// configuration at the same error" is read on (the worst throw, not the optimum).
fn varied_section(model: &Model, arm: &Arm, n: usize) {
    println!(
        "\n## {n} varied throws of the bundled arm (onsets and offsets ±20 ms), atol = rtol / 100\n"
    );
    println!("Error: the worst |range − reference| over the batch (m), each throw's reference ours Rodas5P at rtol 1e-12; throws/s = {n} / best time of the batch; work: means per throw. diffsol's TR-BDF2 and Tsit45, slower than its BDF at every error on the single throw, are left out.\n");
    let tols = [1e-3, 3e-4, 1e-4, 5e-5, 3e-5, 1e-5, 3e-6, 1e-6, 1e-7];
    let ours = [
        Solver::OursLanes(Method::Rodas5P),
        Solver::Ours(Method::Rodas5P),
        Solver::Ours(Method::Rodas4),
    ];
    let mut solvers = ours.to_vec();
    solvers.extend([
        Solver::Diffsol(DsMethod::Bdf, JacMode::Cached),
        Solver::Diffsol(DsMethod::Esdirk34, JacMode::Cached),
    ]);
    let rows = varied_rows(model, arm, n, &solvers, &tols);
    print_rows(&rows, "worst range error [m]", "throws/s", |s| {
        format!("{:.0}", 1.0 / s)
    });
    let targets = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6];
    println!("\nThrows/s at a worst range error (cheapest tolerance from which on every tighter one meets it):\n");
    print_matched(&rows, &solvers, &targets, "m", true);
    println!();
    print_ratios(&rows, &ours, &targets, "m");
}

// ---------------------------------------------------------------------------------------

fn main() {
    let (_, model) = model_spec::load_str(
        model_spec::BUNDLED_ARM,
        std::path::Path::new(model_spec::BUNDLED_ARM_PATH),
    )
    .expect("the bundled arm loads");
    let arm = Arm::from_model(&model).expect("the compiled arm fits the bundled spec");
    // `-- varied [N]`: only the varied batch, of N throws (default `VARIED_THROWS`).
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("varied") {
        let n = args
            .get(1)
            .map(|a| a.parse().expect("N: a number of throws"))
            .unwrap_or(VARIED_THROWS);
        varied_section(&model, &arm, n);
        return;
    }

    // --- HIRES -------------------------------------------------------------------------
    let hires_tols = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12];
    println!("## HIRES (8 states, t in [0, 321.8122]), atol = 1e-4 rtol\n");
    println!("Error: max relative error at t_end against the published reference.\n");
    let hires = hires_table(&hires_tols);
    print_rows(&hires, "max rel err", "time per solve", |s| {
        format!("{:.3} ms", s * 1e3)
    });
    println!("\nTime to reach a max relative error (cheapest tolerance from which on every tighter one meets it):\n");
    let mut hires_solvers: Vec<Solver> = OURS.iter().map(|&m| Solver::Ours(m)).collect();
    hires_solvers.extend(THEIRS.iter().map(|&m| Solver::Diffsol(m, JacMode::Cached)));
    let hires_targets = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9];
    print_matched(&hires, &hires_solvers, &hires_targets, "", false);
    println!();
    let hires_ours: Vec<Solver> = OURS.iter().map(|&m| Solver::Ours(m)).collect();
    print_ratios(&hires, &hires_ours, &hires_targets, "");

    // --- The arm: reference ----------------------------------------------------------------
    println!("\n## One throw of the bundled arm (thesis optimal schedule), atol = rtol / 100\n");
    let reference = our_throw(&model, &arm, Method::Rodas5P, 1e-12).expect("reference throw");
    println!(
        "Reference: ours Rodas5P at rtol 1e-12: range {:.9} m, release at {:.3} s.",
        reference.range_m, reference.release_time_s
    );
    for (m, rtol) in [(DsMethod::Bdf, 1e-12), (DsMethod::Esdirk34, 1e-11)] {
        match diffsol_throw(&model, &arm, m, JacMode::Cached, rtol) {
            Ok((th, _)) => println!(
                "Check: {} at rtol {rtol:.0e}: range {:.9} m (differs by {:.1e} m), release at {:.3} s.",
                Solver::Diffsol(m, JacMode::Cached).name(),
                th.range_m,
                th.range_m - reference.range_m,
                th.release_time_s
            ),
            Err(e) => println!("Check: {m:?} at rtol {rtol:.0e} failed: {e}"),
        }
    }
    println!();

    // --- The arm: work-precision ------------------------------------------------------
    let arm_tols = [
        1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 1e-9, 1e-10,
    ];
    let mut solvers: Vec<Solver> = OURS.iter().map(|&m| Solver::Ours(m)).collect();
    solvers.push(Solver::OursLanes(Method::Rodas5P));
    let ours = solvers.clone();
    solvers.extend(THEIRS.iter().map(|&m| Solver::Diffsol(m, JacMode::Cached)));
    let mut rows = Vec::new();
    for &s in &solvers {
        for &rtol in &arm_tols {
            if low_order(s) && rtol < 1e-8 {
                continue;
            }
            let (seconds, r) = time(
                || match s {
                    Solver::Ours(m) => our_throw(&model, &arm, m, rtol).map(|t| {
                        let w = our_work(&t.work);
                        (t, w)
                    }),
                    Solver::OursLanes(m) => our_lane_throws(&model, m, rtol).map(|t| {
                        let w = our_work(&t.work);
                        (t, w)
                    }),
                    Solver::Diffsol(m, j) => diffsol_throw(&model, &arm, m, j, rtol),
                    Solver::Rk4 => unreachable!(),
                },
                3.0,
            );
            let seconds = match s {
                Solver::OursLanes(_) => seconds / LANE_THROWS as f64,
                _ => seconds,
            };
            let (result, work) = match r {
                Ok((t, w)) => (Ok((t.range_m - reference.range_m).abs()), w),
                Err(e) => (Err(e), Work::default()),
            };
            rows.push(Row {
                solver: s,
                tol: rtol,
                result,
                seconds,
                work,
            });
        }
    }
    // The naive J v closure, at a few tolerances.
    for m in [DsMethod::Bdf, DsMethod::Esdirk34] {
        for rtol in [1e-4, 1e-6, 1e-8] {
            let s = Solver::Diffsol(m, JacMode::PerProduct);
            let (seconds, r) = time(
                || diffsol_throw(&model, &arm, m, JacMode::PerProduct, rtol),
                3.0,
            );
            let (result, work) = match r {
                Ok((t, w)) => (Ok((t.range_m - reference.range_m).abs()), w),
                Err(e) => (Err(e), Work::default()),
            };
            rows.push(Row {
                solver: s,
                tol: rtol,
                result,
                seconds,
                work,
            });
        }
    }
    // RK4 at fixed steps (tol column = h in s).
    for h in [
        2e-3, 1e-3, 7e-4, 5e-4, 4.5e-4, 4e-4, 3e-4, 2e-4, 1.5e-4, 1e-4, 5e-5, 2e-5, 1e-5,
    ] {
        let (seconds, r) = time(|| rk4_throw(&model, &arm, h), 3.0);
        let (result, work) = match r {
            Ok((t, w)) => (Ok((t.range_m - reference.range_m).abs()), w),
            Err(e) => (Err(e), Work::default()),
        };
        rows.push(Row {
            solver: Solver::Rk4,
            tol: h,
            result,
            seconds,
            work,
        });
    }
    println!("Range error |range − reference| (m); throws/s = 1 / best time of one throw (integration, 1 ms sampling, release and limits). For RK4 the tol column is the step h (s).\n");
    print_rows(&rows, "range error [m]", "throws/s", |s| {
        format!("{:.0}", 1.0 / s)
    });
    let targets = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7];
    println!("\nThrows/s at a range error (cheapest tolerance from which on every tighter one meets it):\n");
    solvers.push(Solver::Rk4);
    print_matched(&rows, &solvers, &targets, "m", true);
    match time_to_reach(&rows, Solver::Rk4, 1e-3) {
        Some((sec, h)) => println!(
            "\nRK4: the largest step h with range error ≤ 1 mm (at it and every smaller h run) \
             is {h:e} s, {:.0} throws/s.",
            1.0 / sec
        ),
        None => println!("\nRK4: no step run reaches ≤ 1 mm."),
    }
    println!();
    print_ratios(&rows, &ours, &targets, "m");

    varied_section(&model, &arm, VARIED_THROWS);
}
