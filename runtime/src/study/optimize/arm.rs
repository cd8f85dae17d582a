//! The arm as an optimisation problem: a throw's range as a function of named
//! activation times and spec numbers, Table M3's limits as the constraints.

use std::path::PathBuf;

use model_spec::{ArmSpec, Model, ScheduleEntry, Side};
use rosenbrock::Rosenbrock;

use crate::model::generated::arm::Arm;
use crate::simulate::gradient::{
    gradient_of, schedule_times, GradientSteps, ScheduleTime, TimeKind,
};
use crate::simulate::throw::{simulate, Detail, Limit, Throw, ThrowError};
use crate::study::experiment::{apply_all, InputsError, Variable, VariableError};
use crate::study::optimize::cma_es::CmaEs;
use crate::study::optimize::nelder_mead::{
    minimize, Bounds, Constraints, Eval, OptimizeError, Options, Point, Progress, Stop,
};
use crate::study::optimize::sqp::{self, Linear, SqpOptions, SqpProgress, SqpStop};

/// One variable of an arm search.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// As written: `SE.on_s`, `SF.off_s`, `WE.duration_s`, `SF[1].on_s`, `set:PATH`,
    /// `scale:PATH`.
    pub name: String,
    pub var: Variable,
    pub lo: f64,
    pub hi: f64,
    /// Edge of the initial simplex.
    pub step: f64,
    /// The value in the start spec (1 for a `scale:`).
    pub start: f64,
}

/// A throw's range as a function of some of its inputs.
#[derive(Debug, Clone)]
pub struct ArmProblem {
    pub base: ArmSpec,
    pub spec_path: PathBuf,
    pub params: Vec<Param>,
    pub solver: Rosenbrock,
    /// Times per release interval (1 ms) at which the Table M3 limits are checked: 1 is
    /// the thesis's rule and a batch's; `throwsim throw --per-interval N` checks N.
    pub limit_samples: usize,
    /// The base's value of each `scale:` path.
    scale_base: Vec<f64>,
}

/// The activation times of a spec's schedule, as variable names: agonists first, then
/// antagonists, each muscle in spec order, its onsets then offsets (for the thesis arm:
/// SE, EE, WF onsets; SF, EF, WE onsets and offsets: nine).
pub fn default_vary(spec: &ArmSpec) -> Vec<String> {
    let mut out = Vec::new();
    for side in [Side::Agonist, Side::Antagonist] {
        for m in spec.muscles.iter().filter(|m| m.side == side) {
            let entries: Vec<&ScheduleEntry> = spec
                .schedule
                .iter()
                .filter(|e| e.muscle == m.name)
                .collect();
            for (k, e) in entries.iter().enumerate() {
                let who = if k == 0 {
                    m.name.clone()
                } else {
                    format!("{}[{k}]", m.name)
                };
                out.push(format!("{who}.on_s"));
                if e.off_s.is_some() {
                    out.push(format!("{who}.off_s"));
                }
            }
        }
    }
    out
}

/// One `--vary` argument.
#[derive(Debug, Clone, PartialEq)]
pub struct VarySpec {
    pub name: String,
    pub var: Variable,
    /// `LO:HI` when given.
    pub bounds: Option<(f64, f64)>,
}

/// A `--vary` argument that is not `VAR` or `VAR=LO:HI`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VaryError {
    /// Bounds not written `LO:HI`.
    Bounds { arg: String },
    /// A bound that is not a number.
    Number { arg: String, text: String },
    /// Not a variable.
    Variable(VariableError),
}

impl std::fmt::Display for VaryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            VaryError::Bounds { arg } => write!(f, "--vary {arg}: bounds are written LO:HI"),
            VaryError::Number { arg, text } => write!(f, "--vary {arg}: `{text}` is not a number"),
            VaryError::Variable(e) => write!(f, "--vary {e}"),
        }
    }
}

impl std::error::Error for VaryError {}

/// `VAR` or `VAR=LO:HI` (bounds required for `set:` and `scale:`).
pub fn parse_vary(arg: &str) -> Result<VarySpec, VaryError> {
    let (name, bounds) = match arg.split_once('=') {
        Some((n, b)) => {
            let (lo, hi) = b.split_once(':').ok_or_else(|| VaryError::Bounds {
                arg: arg.to_string(),
            })?;
            let num = |s: &str| {
                s.trim().parse::<f64>().map_err(|_| VaryError::Number {
                    arg: arg.to_string(),
                    text: s.to_string(),
                })
            };
            (n.trim(), Some((num(lo)?, num(hi)?)))
        }
        None => (arg.trim(), None),
    };
    let var = Variable::parse(name).map_err(VaryError::Variable)?;
    Ok(VarySpec {
        name: name.to_string(),
        var,
        bounds,
    })
}

/// The index in `spec.schedule` of a muscle's k-th activation (in listed order, as in
/// experiment files).
fn entry_index(spec: &ArmSpec, muscle: &str, k: usize) -> Option<usize> {
    spec.schedule
        .iter()
        .enumerate()
        .filter(|(_, e)| e.muscle == muscle)
        .map(|(i, _)| i)
        .nth(k)
}

/// Why a point of the search has no throw.
#[derive(Debug, Clone, PartialEq)]
pub enum PointError {
    /// Its inputs cannot be applied, or the spec they give breaks a rule.
    Inputs(InputsError),
    /// The throw failed.
    Throw(ThrowError),
}

impl std::fmt::Display for PointError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PointError::Inputs(e) => e.fmt(f),
            PointError::Throw(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for PointError {}

impl From<InputsError> for PointError {
    fn from(e: InputsError) -> Self {
        PointError::Inputs(e)
    }
}

impl From<ThrowError> for PointError {
    fn from(e: ThrowError) -> Self {
        PointError::Throw(e)
    }
}

/// By how much a schedule breaks its order (s): offsets at or before their onsets, and
/// activations of one muscle that overlap. 0 when it keeps it.
fn schedule_excess(spec: &ArmSpec) -> f64 {
    let dt = spec.throw.sample_interval_s;
    let mut excess = 0.0;
    for m in &spec.muscles {
        let mut acts: Vec<(f64, f64)> = spec
            .schedule
            .iter()
            .filter(|e| e.muscle == m.name)
            .map(|e| (e.on_s, e.off_s.unwrap_or(f64::INFINITY)))
            .collect();
        for &(on, off) in &acts {
            if off <= on {
                excess += on - off + dt;
            }
        }
        acts.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in acts.windows(2) {
            if w[1].0 < w[0].1 {
                excess += if w[0].1.is_finite() {
                    w[0].1 - w[1].0 + dt
                } else {
                    1.0
                };
            }
        }
    }
    excess
}

/// Violations of a schedule's order rank after every simulated throw, whatever its
/// excess (a normalised limit excess of 1 is a whole radian or a whole torque limit).
const SCHEDULE_TIER: f64 = 1e3;

/// The normalised excess of a throw over its limits: Σ `max_excess` / scale, the scale
/// 1 rad for an angle limit and the limit itself for a torque limit.
pub fn limit_excess(th: &Throw) -> f64 {
    th.violations
        .iter()
        .map(|v| {
            if matches!(v.limit, Limit::Torque { .. }) && v.limit_value > 0.0 {
                v.max_excess / v.limit_value
            } else {
                v.max_excess
            }
        })
        .sum()
}

impl ArmProblem {
    /// Vary `vary` (each `VAR` or `VAR=LO:HI`; empty: every activation time of the
    /// schedule) of `base`, whose file is `spec_path` (for messages), simulating with
    /// `solver`. `time_step`: edge of the initial simplex for times (s); a spec number's
    /// is a tenth of its bounds' width.
    ///
    /// Default bounds: an onset in [0, end − sample interval], an offset in
    /// [0, end], a duration in [sample interval, end].
    pub fn new(
        base: ArmSpec,
        spec_path: PathBuf,
        vary: &[String],
        solver: Rosenbrock,
        time_step: f64,
    ) -> Result<ArmProblem, OptimizeError> {
        let input = OptimizeError::Input;
        model_spec::check(&base, &spec_path).map_err(|e| input(e.to_string()))?;
        if !(time_step.is_finite() && time_step > 0.0) {
            return Err(input(format!("time step {time_step}: must be > 0")));
        }
        let names = if vary.is_empty() {
            default_vary(&base)
        } else {
            vary.to_vec()
        };
        if names.is_empty() {
            return Err(input(
                "nothing to vary: the schedule has no activations".into(),
            ));
        }
        let end = base.throw.end_time_s;
        let dt = base.throw.sample_interval_s;
        let mut params: Vec<Param> = Vec::new();
        let mut scale_base = Vec::new();
        for arg in &names {
            let VarySpec { name, var, bounds } =
                parse_vary(arg).map_err(|e| input(e.to_string()))?;
            if params.iter().any(|p| p.var == var) {
                return Err(input(format!("--vary {name}: named twice")));
            }
            let activation = |muscle: &str, k: usize| -> Result<&ScheduleEntry, OptimizeError> {
                if !base.muscles.iter().any(|m| m.name == muscle) {
                    let all: Vec<&str> = base.muscles.iter().map(|m| m.name.as_str()).collect();
                    return Err(input(format!(
                        "--vary {name}: no muscle named {muscle:?} (muscles: {})",
                        all.join(", ")
                    )));
                }
                entry_index(&base, muscle, k)
                    .map(|i| &base.schedule[i])
                    .ok_or_else(|| {
                        input(format!(
                            "--vary {name}: {muscle} has no activation {k} in the start schedule (give it one with --muscle)"
                        ))
                    })
            };
            let (start, default_bounds, base_value) = match &var {
                Variable::Onset { muscle, k } => {
                    (activation(muscle, *k)?.on_s, Some((0.0, end - dt)), 1.0)
                }
                Variable::Offset { muscle, k } => {
                    let e = activation(muscle, *k)?;
                    let off = e.off_s.ok_or_else(|| {
                        input(format!(
                            "--vary {name}: {muscle} stays on to the end in the start schedule; give it an offset first (--muscle {muscle}=ON:OFF)"
                        ))
                    })?;
                    (off, Some((0.0, end)), 1.0)
                }
                Variable::Duration { muscle, k } => {
                    let e = activation(muscle, *k)?;
                    let off = e.off_s.ok_or_else(|| {
                        input(format!(
                            "--vary {name}: {muscle} stays on to the end in the start schedule; give it an offset first (--muscle {muscle}=ON:OFF)"
                        ))
                    })?;
                    (off - e.on_s, Some((dt, end)), 1.0)
                }
                // An activation's level, within (0, 1] (docs/model.md).
                Variable::Level { muscle, k } => (
                    activation(muscle, *k)?.level.unwrap_or(1.0),
                    Some((0.01, 1.0)),
                    1.0,
                ),
                Variable::Set(p) => {
                    let v = model_spec::get_number(&base, p)
                        .map_err(|e| input(format!("--vary {name}: {e}")))?;
                    (v, None, v)
                }
                Variable::Scale(p) => {
                    let v = model_spec::get_number(&base, p)
                        .map_err(|e| input(format!("--vary {name}: {e}")))?;
                    (1.0, None, v)
                }
            };
            let (lo, hi) = bounds.or(default_bounds).ok_or_else(|| {
                input(format!(
                    "--vary {name}: a spec number needs bounds (--vary {name}=LO:HI)"
                ))
            })?;
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(input(format!(
                    "--vary {name}: bounds [{lo}, {hi}] are empty"
                )));
            }
            if !(lo <= start && start <= hi) {
                return Err(input(format!(
                    "--vary {name}: the start value {start} lies outside [{lo}, {hi}]"
                )));
            }
            let step = match var {
                Variable::Set(_) | Variable::Scale(_) | Variable::Level { .. } => 0.1 * (hi - lo),
                _ => time_step.min(0.5 * (hi - lo)),
            };
            params.push(Param {
                name,
                var,
                lo,
                hi,
                step,
                start,
            });
            scale_base.push(base_value);
        }
        Ok(ArmProblem {
            base,
            spec_path,
            params,
            solver,
            limit_samples: 1,
            scale_base,
        })
    }

    fn simulate(&self, model: &Model) -> Result<Throw, ThrowError> {
        let arm = Arm::from_model(model)?;
        let detail = match self.limit_samples {
            0 | 1 => Detail::Summary,
            per => Detail::Trajectory { per_interval: per },
        };
        let mut th = simulate(model, arm, &model.schedule, &self.solver, detail)?;
        th.trajectory = None;
        Ok(th)
    }

    /// The spec numbers among the variables at `x`, as `PATH=VALUE` for `--set`.
    pub fn sets_at(&self, x: &[f64]) -> Vec<String> {
        self.params
            .iter()
            .zip(x)
            .zip(&self.scale_base)
            .filter_map(|((p, &v), &b)| match &p.var {
                Variable::Set(path) => Some(format!("{path}={v}")),
                Variable::Scale(path) => Some(format!("{path}={}", b * v)),
                _ => None,
            })
            .collect()
    }

    pub fn dim(&self) -> usize {
        self.params.len()
    }

    pub fn start(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.start).collect()
    }

    pub fn bounds(&self) -> Bounds {
        Bounds {
            lo: self.params.iter().map(|p| p.lo).collect(),
            hi: self.params.iter().map(|p| p.hi).collect(),
        }
    }

    pub fn steps(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.step).collect()
    }

    /// The spec with the variables at `x` (not validated), built as a batch builds its
    /// throws ([`apply_all`]).
    pub fn spec_at(&self, x: &[f64]) -> Result<ArmSpec, InputsError> {
        let mut spec = self.base.clone();
        apply_all(
            &mut spec,
            self.params.iter().map(|p| &p.var).zip(x.iter().copied()),
        )?;
        Ok(spec)
    }

    /// The validated model at `x`.
    pub fn model_at(&self, x: &[f64]) -> Result<Model, InputsError> {
        Ok(model_spec::check(&self.spec_at(x)?, &self.spec_path)?)
    }

    /// The throw at `x` (summary detail).
    pub fn throw_at(&self, x: &[f64]) -> Result<(Model, Throw), PointError> {
        let model = self.model_at(x)?;
        let th = self.simulate(&model)?;
        Ok((model, th))
    }

    /// The objective: minus the range, violation the normalised limit excess
    /// ([`limit_excess`]); a schedule out of order ranks after every simulated throw by
    /// its excess; other invalid inputs and failed integrations are not evaluable.
    pub fn evaluate(&self, x: &[f64]) -> Eval {
        match self.model_or_eval(x) {
            Ok(model) => throw_eval(self.simulate(&model)),
            Err(e) => e,
        }
    }

    /// The validated model at `x`, or the evaluation of a point that has none: a
    /// schedule out of order ranks after every simulated throw by its excess, other
    /// invalid inputs are not evaluable.
    fn model_or_eval(&self, x: &[f64]) -> Result<Model, Eval> {
        let spec = self.spec_at(x).map_err(|_| Eval::FAILED)?;
        model_spec::check(&spec, &self.spec_path).map_err(|_| {
            let ex = schedule_excess(&spec);
            if ex > 0.0 {
                Eval {
                    value: f64::INFINITY,
                    violation: SCHEDULE_TIER + ex,
                }
            } else {
                Eval::FAILED
            }
        })
    }
}

/// A throw's evaluation: minus its range, its normalised limit excess as the violation; a
/// failed integration is not evaluable.
fn throw_eval(th: Result<Throw, ThrowError>) -> Eval {
    match th {
        Err(_) => Eval::FAILED,
        Ok(th) if th.acceptable => Eval::feasible(-th.range_m),
        Ok(th) => Eval {
            value: -th.range_m,
            // Strictly positive and below the schedule tier.
            violation: limit_excess(&th).clamp(f64::MIN_POSITIVE, SCHEDULE_TIER * 0.999),
        },
    }
}

/// The result of an arm search.
#[derive(Debug, Clone)]
pub struct ArmOptimum {
    pub names: Vec<String>,
    pub start_x: Vec<f64>,
    /// The start throw (`Err`: its inputs are invalid or it failed).
    pub start: Result<(Model, Throw), PointError>,
    pub best_x: Vec<f64>,
    /// The spec of the optimum (`model_spec::to_ron` writes it for `--spec`).
    pub best_spec: ArmSpec,
    pub best_model: Model,
    /// Acceptable, always.
    pub best: Throw,
    /// Plain throws simulated (for the gradient search: its trial points).
    pub evaluations: usize,
    pub iterations: usize,
    pub restarts: usize,
    pub stop: SearchStop,
    /// Throws differentiated (the gradient search; 0 for Nelder–Mead).
    pub gradients: usize,
    /// What the search cost in time, where measured (the gradient search).
    pub cost: Option<SearchCost>,
    /// The gradient search's hops made, and the range each one's run reached (m).
    pub hops: usize,
    pub hop_ranges: Vec<f64>,
}

/// Why a search stopped: Nelder–Mead's reason or the gradient search's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(untagged)]
pub enum SearchStop {
    NelderMead(Stop),
    Gradient(SqpStop),
    CmaEs(CmaStop),
}

/// Why a CMA-ES search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum CmaStop {
    /// The distribution's largest axis shrank below `x_tol_rel` of a step.
    Converged,
    /// The next generation would pass `max_evals`.
    Budget,
}

/// The time a gradient search spent in throws, to express its cost in plain throws.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SearchCost {
    /// Plain throws and the time they took (s, one thread).
    pub plain_throws: usize,
    pub plain_s: f64,
    /// Differentiated throws and the time they took (s).
    pub gradient_throws: usize,
    pub gradient_s: f64,
}

impl SearchCost {
    /// The whole cost in plain throws: the plain ones plus the differentiated ones' time
    /// over the mean plain throw's, measured in the same run.
    pub fn throw_equivalents(&self) -> f64 {
        let per_throw = self.plain_s / self.plain_throws.max(1) as f64;
        self.plain_throws as f64 + self.gradient_s / per_throw
    }
}

/// The search method of [`optimize_arm`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Search {
    /// The bounded Nelder–Mead simplex with restarts ([`super::nelder_mead`]): needs
    /// nothing but throws, takes any variable.
    #[default]
    NelderMead,
    /// Trust-region SQP on exact gradients ([`super::sqp`]): the schedule's on and off
    /// times only, the limits at the 1 ms samples.
    Gradient,
    /// CMA-ES ([`super::cma_es`]), a global search: each generation's throws run
    /// together in SIMD lanes and on the threads; any variable; the limits at the 1 ms
    /// samples.
    CmaEs,
}

/// Settings of [`optimize_arm`].
#[derive(Debug, Clone, PartialEq)]
pub struct ArmOptions {
    pub max_evals: usize,
    pub constraints: Constraints,
    /// Simplex convergence, relative to the initial step.
    pub x_tol_rel: f64,
    /// Improvement of the range (m) a restart must bring to go on (default 0.1 mm, far
    /// below what the model can claim).
    pub f_tol_m: f64,
    pub max_restarts: usize,
    pub parallel: bool,
    /// Threads for the throws evaluated together (0: all cores). Not in the result.
    pub threads: usize,
    pub search: Search,
    /// Gradient search: runs from the best point moved at random by up to half a step
    /// per variable, after the first, and their seed.
    pub hops: usize,
    pub seed: u64,
    /// CMA-ES: throws a generation, a multiple of the lane width
    /// ([`crate::simulate::lanes::LANES`]).
    pub population: usize,
}

impl Default for ArmOptions {
    fn default() -> Self {
        ArmOptions {
            max_evals: 2000,
            constraints: Constraints::FeasibilityFirst,
            x_tol_rel: 1e-3,
            f_tol_m: 1e-4,
            max_restarts: 20,
            parallel: true,
            threads: 0,
            search: Search::NelderMead,
            hops: 3,
            seed: 1,
            population: 2 * crate::simulate::lanes::LANES,
        }
    }
}

/// Search for the longest acceptable throw. Fails with [`OptimizeError::NoFeasible`]
/// when no acceptable throw was met: an unacceptable one is never returned.
pub fn optimize_arm(
    problem: &ArmProblem,
    opts: &ArmOptions,
    progress: &mut (dyn FnMut(&Progress) + Send),
) -> Result<ArmOptimum, OptimizeError> {
    if opts.search == Search::Gradient {
        return optimize_arm_gradient(problem, opts, &mut |p: &SqpProgress| {
            let best = p.best_feasible.map(|v| Point {
                x: Vec::new(),
                eval: Eval::feasible(v),
            });
            progress(&Progress {
                evaluations: p.evaluations,
                iterations: p.iteration,
                restarts: 0,
                best_feasible: best.as_ref(),
                restarted: false,
            })
        });
    }
    if opts.search == Search::CmaEs {
        return optimize_arm_cma_es(problem, opts, progress);
    }
    let x0 = problem.start();
    let mut o = Options::new(problem.steps());
    o.max_evals = opts.max_evals;
    o.constraints = opts.constraints;
    o.x_tol_rel = opts.x_tol_rel;
    o.f_tol = opts.f_tol_m;
    o.max_restarts = opts.max_restarts;
    o.parallel = opts.parallel;
    let f = |x: &[f64]| problem.evaluate(x);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .map_err(|e| OptimizeError::Internal(format!("cannot start threads: {e}")))?;
    let m = pool.install(|| minimize(&f, &x0, &problem.bounds(), &o, progress))?;
    let best = m.best_feasible.ok_or_else(|| {
        OptimizeError::NoFeasible(format!(
            "no acceptable throw in {} evaluations (the best had a normalised limit excess of {:.4})",
            m.evaluations, m.best.eval.violation
        ))
    })?;
    let (best_model, th, best_spec) = resimulate(problem, &best.x, -best.eval.value)?;
    Ok(ArmOptimum {
        best_spec,
        names: problem.params.iter().map(|p| p.name.clone()).collect(),
        start: problem.throw_at(&x0),
        start_x: x0,
        best_x: best.x,
        best_model,
        best: th,
        evaluations: m.evaluations,
        iterations: m.iterations,
        restarts: m.restarts,
        stop: SearchStop::NelderMead(m.stop),
        gradients: 0,
        hops: 0,
        hop_ranges: Vec::new(),
        cost: None,
    })
}

/// The optimum at `x` simulated again, with its spec: it must be acceptable and give the
/// range the search saw, `range_m`, to the bit.
fn resimulate(
    problem: &ArmProblem,
    x: &[f64],
    range_m: f64,
) -> Result<(Model, Throw, ArmSpec), OptimizeError> {
    let (model, th) = problem
        .throw_at(x)
        .map_err(|e| OptimizeError::Internal(format!("the optimum does not re-simulate: {e}")))?;
    if !th.acceptable || th.range_m != range_m {
        return Err(OptimizeError::Internal(
            "the optimum's throw differs when simulated again".into(),
        ));
    }
    let spec = problem
        .spec_at(x)
        .map_err(|e| OptimizeError::Internal(e.to_string()))?;
    Ok((model, th, spec))
}

/// Table M3's limits in the order of [`crate::simulate::gradient::LimitMargin`]s: each
/// joint's smallest and largest angle (proximal to distal), then each muscle's torque;
/// with the unit a margin is divided by to make the constraints comparable (as
/// [`limit_excess`]: 1 rad for an angle, the limit itself for a torque).
fn limits_in_order(model: &Model) -> Vec<(Limit, f64)> {
    let mut out = Vec::new();
    for s in &model.segments {
        let joint = s.joint.name.clone();
        out.push((
            Limit::MinAngle {
                joint: joint.clone(),
            },
            1.0,
        ));
        out.push((Limit::MaxAngle { joint }, 1.0));
    }
    for m in &model.muscles {
        out.push((
            Limit::Torque {
                muscle: m.name.clone(),
            },
            m.torque_limit_nm.abs().max(f64::MIN_POSITIVE),
        ));
    }
    out
}

/// The smallest separation the gradient search keeps between consecutive times of one
/// muscle (an onset and its offset, an offset and the next onset): the sample interval,
/// the separation [`schedule_excess`] asks of Nelder–Mead's points. Times that coincide
/// are a kink of the range, where no derivative exists.
fn order_separation(model: &Model) -> f64 {
    model.sample_interval_s
}

/// The arm as an [`sqp::Problem`]: value −range (m), one constraint per Table M3 limit.
struct GradientArm<'a> {
    problem: &'a ArmProblem,
    /// Per variable, its time's index in [`schedule_times`] of the models.
    time_index: Vec<usize>,
    limits: Vec<(Limit, f64)>,
    /// The last evaluated point's model and throw, for its gradient.
    last: Option<(Vec<f64>, Model, Throw)>,
    cost: SearchCost,
}

impl GradientArm<'_> {
    fn sample(&self, th: &Throw) -> sqp::Sample {
        let mut violation = vec![0.0; self.limits.len()];
        for v in &th.violations {
            if let Some(j) = self.limits.iter().position(|(l, _)| *l == v.limit) {
                violation[j] = v.max_excess.max(f64::MIN_POSITIVE) / self.limits[j].1;
            }
        }
        sqp::Sample {
            value: -th.range_m,
            violation,
        }
    }
}

impl sqp::Problem for GradientArm<'_> {
    fn dim(&self) -> usize {
        self.time_index.len()
    }

    fn evaluate(&mut self, x: &[f64]) -> Option<sqp::Sample> {
        let model = self.problem.model_at(x).ok()?;
        let started = std::time::Instant::now();
        let th = self.problem.simulate(&model);
        self.cost.plain_s += started.elapsed().as_secs_f64();
        self.cost.plain_throws += 1;
        let th = th.ok()?;
        let s = self.sample(&th);
        self.last = Some((x.to_vec(), model, th));
        Some(s)
    }

    fn gradient(&mut self, x: &[f64], _: &sqp::Sample) -> Option<sqp::Gradient> {
        let (at, model, th) = self.last.take()?;
        if at != x {
            return None;
        }
        let arm = Arm::from_model(&model).ok()?;
        let started = std::time::Instant::now();
        let g = gradient_of(
            &model,
            arm,
            &model.schedule,
            &self.problem.solver,
            GradientSteps::Controlled,
            &[],
            th,
        );
        self.cost.gradient_s += started.elapsed().as_secs_f64();
        self.cost.gradient_throws += 1;
        let g = g.ok()?;
        if g.margins.len() != self.limits.len()
            || g.margins
                .iter()
                .zip(&self.limits)
                .any(|(m, (l, _))| m.limit != *l)
        {
            return None;
        }
        Some(sqp::Gradient {
            value: self
                .time_index
                .iter()
                .map(|&k| -g.times[k].d_range_followed_m_per_s)
                .collect(),
            constraints: g
                .margins
                .iter()
                .zip(&self.limits)
                .map(|(m, (_, unit))| m.margin / unit)
                .collect(),
            constraint_gradients: g
                .margins
                .iter()
                .zip(&self.limits)
                .map(|(m, (_, unit))| {
                    self.time_index
                        .iter()
                        .map(|&k| m.gradient[k] / unit)
                        .collect()
                })
                .collect(),
        })
    }
}

/// [`optimize_arm`] with [`Search::Gradient`]: trust-region SQP from the start, the limits
/// as constraints, the schedule's order as linear constraints. `opts.max_evals` bounds
/// the plain throws and the differentiated ones together.
pub fn optimize_arm_gradient(
    problem: &ArmProblem,
    opts: &ArmOptions,
    progress: &mut dyn FnMut(&SqpProgress),
) -> Result<ArmOptimum, OptimizeError> {
    let input = OptimizeError::Input;
    if problem.limit_samples > 1 {
        return Err(input(
            "the gradient search checks the limits at the 1 ms samples: --limit-samples needs the Nelder-Mead search".into(),
        ));
    }
    let x0 = problem.start();
    let model0 = problem
        .model_at(&x0)
        .map_err(|e| input(format!("the start: {e}")))?;
    // Each variable's time among the model's schedule times. The model lists a muscle's
    // activations by onset, the spec (and the variables' `[k]`) as written: match them by
    // rank, which the order constraints below keep.
    let times = schedule_times(&model0.schedule);
    let muscle_index = |name: &str| model0.muscles.iter().position(|m| m.name == name);
    let mut time_index = Vec::new();
    for p in &problem.params {
        let (muscle, k, kind) = match &p.var {
            Variable::Onset { muscle, k } => (muscle, *k, TimeKind::On),
            Variable::Offset { muscle, k } => (muscle, *k, TimeKind::Off),
            _ => {
                return Err(input(format!(
                    "--vary {}: the gradient search differentiates on and off times only (MUSCLE.on_s, MUSCLE.off_s); use the Nelder-Mead search for it",
                    p.name
                )))
            }
        };
        let mi = muscle_index(muscle)
            .ok_or_else(|| input(format!("--vary {}: no such muscle", p.name)))?;
        let listed: Vec<f64> = problem
            .base
            .schedule
            .iter()
            .filter(|e| e.muscle == *muscle)
            .map(|e| e.on_s)
            .collect();
        let on = listed[k];
        let rank = listed.iter().filter(|&&o| o < on).count()
            + listed[..k].iter().filter(|&&o| o == on).count();
        let t = ScheduleTime {
            muscle: mi,
            activation: rank,
            kind,
        };
        let at = times.iter().position(|u| *u == t).ok_or_else(|| {
            OptimizeError::Internal(format!("{}: not among the schedule's times", p.name))
        })?;
        time_index.push(at);
    }
    // The schedule's order: each muscle's times, in order, at least the separation apart.
    let sep = order_separation(&model0);
    let mut linear = Vec::new();
    for (mi, acts) in model0.schedule.iter().enumerate() {
        let mut sequence: Vec<(ScheduleTime, f64)> = Vec::new();
        for (a, act) in acts.iter().enumerate() {
            let at = |kind| ScheduleTime {
                muscle: mi,
                activation: a,
                kind,
            };
            sequence.push((at(TimeKind::On), act.on_s));
            if let Some(off) = act.off_s {
                sequence.push((at(TimeKind::Off), off));
            }
        }
        for w in sequence.windows(2) {
            let var = |t: &ScheduleTime| time_index.iter().position(|&k| times[k] == *t);
            let (first, second) = (var(&w[0].0), var(&w[1].0));
            if first.is_none() && second.is_none() {
                continue;
            }
            let mut coefficients = vec![0.0; problem.dim()];
            let mut bound = sep;
            match second {
                Some(i) => coefficients[i] += 1.0,
                None => bound -= w[1].1,
            }
            match first {
                Some(i) => coefficients[i] -= 1.0,
                None => bound += w[0].1,
            }
            linear.push(Linear {
                coefficients,
                bound,
            });
        }
    }
    let mut arm = GradientArm {
        problem,
        time_index,
        limits: limits_in_order(&model0),
        last: None,
        cost: SearchCost {
            plain_throws: 0,
            plain_s: 0.0,
            gradient_throws: 0,
            gradient_s: 0.0,
        },
    };
    let mut o = SqpOptions::new(problem.steps());
    // A run ends where its model promises less than a tenth of `f_tol_m` (10 µm by
    // default): the hops, not a tighter polish, are where the range is won.
    o.f_tol = 0.1 * opts.f_tol_m;
    let bounds = problem.bounds();
    // Restarts, as Nelder–Mead's: a fresh Hessian and trust region from the best point,
    // while a run gains more than `f_tol_m`. The range's kinks (the release moving to
    // another sample, a limit's tightest sample moving) can stall a quasi-Newton model
    // that a fresh one gets past.
    let (mut evaluations, mut gradients, mut iterations, mut restarts, mut hops) = (0, 0, 0, 0, 0);
    let mut hop_ranges = Vec::new();
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut from = x0.clone();
    let stop = loop {
        o.max_evals = opts
            .max_evals
            .saturating_sub(evaluations + gradients)
            .max(2);
        o.max_gradients = o.max_evals;
        let (e0, g0) = (evaluations, gradients);
        let mut forward = |p: &SqpProgress| {
            progress(&SqpProgress {
                evaluations: p.evaluations + e0,
                gradients: p.gradients + g0,
                ..*p
            })
        };
        let r = sqp::minimize(
            &mut arm,
            &from,
            &bounds.lo,
            &bounds.hi,
            &linear,
            &o,
            &mut forward,
        )
        .map_err(|e| input(e.to_string()))?;
        evaluations += r.evaluations;
        gradients += r.gradients;
        iterations += r.iterations;
        let before = best.as_ref().map(|b| b.1);
        if let Some((x, s)) = &r.best_feasible {
            if before.is_none_or(|b| -s.value > b) {
                best = Some((x.clone(), -s.value));
            }
        }
        let gained = match (before, &best) {
            (Some(b), Some((_, now))) => now - b > opts.f_tol_m,
            (None, Some(_)) => true,
            _ => false,
        };
        if !gained
            || r.stop == SqpStop::Budget
            || restarts >= opts.max_restarts
            || evaluations + gradients >= opts.max_evals
        {
            break r.stop;
        }
        restarts += 1;
        from = best.as_ref().expect("gained").0.clone();
    };
    // Hops (basin hopping): the range has many local optima a few milliseconds apart
    // (docs/optimisation.md), and a local search stops at the first. Each hop starts a
    // run from the best point moved by up to half a step per variable (seeded, so the
    // search is reproducible), and keeps its optimum if it is better.
    let steps = problem.steps();
    let mut rng = testkit::SplitMix64(opts.seed);
    for _ in 0..opts.hops {
        if evaluations + gradients >= opts.max_evals {
            break;
        }
        let Some((bx, br)) = best.clone() else { break };
        let x: Vec<f64> = bx
            .iter()
            .zip(&steps)
            .enumerate()
            .map(|(i, (v, step))| {
                (v + step * (rng.next_f64() - 0.5)).clamp(bounds.lo[i], bounds.hi[i])
            })
            .collect();
        hops += 1;
        o.max_evals = opts
            .max_evals
            .saturating_sub(evaluations + gradients)
            .max(2);
        o.max_gradients = o.max_evals;
        // A hop that breaks the schedule's order, or whose start cannot be simulated, is
        // spent without a run.
        let (e0, g0) = (evaluations, gradients);
        let mut forward = |p: &SqpProgress| {
            progress(&SqpProgress {
                evaluations: p.evaluations + e0,
                gradients: p.gradients + g0,
                ..*p
            })
        };
        let Ok(r) = sqp::minimize(
            &mut arm,
            &x,
            &bounds.lo,
            &bounds.hi,
            &linear,
            &o,
            &mut forward,
        ) else {
            continue;
        };
        evaluations += r.evaluations;
        gradients += r.gradients;
        iterations += r.iterations;
        if let Some((x, s)) = &r.best_feasible {
            hop_ranges.push(-s.value);
            if -s.value > br {
                best = Some((x.clone(), -s.value));
            }
        }
    }
    let (best_x, best_range) = best.ok_or_else(|| {
        OptimizeError::NoFeasible(format!(
            "no acceptable throw in {evaluations} throws and {gradients} gradients"
        ))
    })?;
    let (best_model, th, best_spec) = resimulate(problem, &best_x, best_range)?;
    Ok(ArmOptimum {
        names: problem.params.iter().map(|p| p.name.clone()).collect(),
        start: problem.throw_at(&x0),
        start_x: x0,
        best_x,
        best_spec,
        best_model,
        best: th,
        evaluations,
        iterations,
        restarts,
        stop: SearchStop::Gradient(stop),
        gradients,
        hops,
        hop_ranges,
        cost: Some(arm.cost),
    })
}

/// [`optimize_arm`] with [`Search::CmaEs`]: generations of `opts.population` throws from a
/// distribution around the start, of a step's spread per variable, until its largest
/// axis is below `opts.x_tol_rel` of a step or the budget would be passed. A point
/// outside the bounds is simulated at its nearest point within them and ranks as
/// unacceptable by its distance (in steps), so the search learns to stay inside.
pub fn optimize_arm_cma_es(
    problem: &ArmProblem,
    opts: &ArmOptions,
    progress: &mut (dyn FnMut(&Progress) + Send),
) -> Result<ArmOptimum, OptimizeError> {
    use rayon::prelude::*;
    let input = OptimizeError::Input;
    let lanes = crate::simulate::lanes::LANES;
    if problem.limit_samples > 1 {
        return Err(input(
            "CMA-ES runs its throws in lanes, which check the limits at the 1 ms samples: --limit-samples needs the Nelder-Mead search".into(),
        ));
    }
    if opts.population < lanes || !opts.population.is_multiple_of(lanes) {
        return Err(input(format!(
            "--population {}: must be a multiple of the lane width, {lanes}",
            opts.population
        )));
    }
    let x0 = problem.start();
    let steps = problem.steps();
    let bounds = problem.bounds();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .map_err(|e| OptimizeError::Internal(format!("cannot start threads: {e}")))?;
    let mut es = CmaEs::new(&x0, &steps, 1.0, opts.population, opts.seed);
    // The start counts, as Nelder–Mead's does: the search never returns less.
    let start = problem.throw_at(&x0);
    let mut best: Option<Point> = match &start {
        Ok((_, th)) if th.acceptable => Some(Point {
            x: x0.clone(),
            eval: Eval::feasible(-th.range_m),
        }),
        _ => None,
    };
    let mut evaluations = 1;
    let stop = loop {
        if evaluations + opts.population > opts.max_evals {
            break CmaStop::Budget;
        }
        if es.generation() > 0 && es.spread() < opts.x_tol_rel {
            break CmaStop::Converged;
        }
        let asked = es.ask();
        // Each point at its nearest within the bounds, and how far outside it was.
        let inside: Vec<(Vec<f64>, f64)> = asked
            .iter()
            .map(|x| {
                let mut y = x.clone();
                bounds.project(&mut y);
                let out = x
                    .iter()
                    .zip(&y)
                    .zip(&steps)
                    .map(|((a, b), s)| ((a - b) / s).powi(2))
                    .sum::<f64>()
                    .sqrt();
                (y, out)
            })
            .collect();
        let models: Vec<Result<Model, Eval>> = inside
            .iter()
            .map(|(y, _)| problem.model_or_eval(y))
            .collect();
        let valid: Vec<&Model> = models.iter().filter_map(|m| m.as_ref().ok()).collect();
        // The throws in lanes, a lane-width chunk per task: a throw's numbers do not
        // depend on its lane or its chunk, so neither do the threads.
        let throws: Vec<Result<Throw, ThrowError>> = pool.install(|| {
            valid
                .par_chunks(lanes)
                .map(|chunk| crate::simulate::lanes::simulate_many(chunk, &problem.solver))
                .collect::<Vec<_>>()
                .into_iter()
                .flatten()
                .collect()
        });
        evaluations += opts.population;
        let mut throws = throws.into_iter();
        let evals: Vec<Eval> = models
            .iter()
            .zip(&inside)
            .map(|(m, (_, out))| {
                let e = match m {
                    Ok(_) => throw_eval(throws.next().expect("one throw per valid model")),
                    Err(e) => *e,
                };
                if *out > 0.0 {
                    Eval {
                        value: e.value,
                        violation: e.violation.max(f64::MIN_POSITIVE) + out,
                    }
                } else {
                    e
                }
            })
            .collect();
        for ((y, _), e) in inside.iter().zip(&evals) {
            if e.is_feasible() && best.as_ref().is_none_or(|b| e.value < b.eval.value) {
                best = Some(Point {
                    x: y.clone(),
                    eval: *e,
                });
            }
        }
        es.tell(&evals);
        progress(&Progress {
            evaluations,
            iterations: es.generation(),
            restarts: 0,
            best_feasible: best.as_ref(),
            restarted: false,
        });
    };
    let best = best.ok_or_else(|| {
        OptimizeError::NoFeasible(format!("no acceptable throw in {evaluations} evaluations"))
    })?;
    // A throw in a lane is the throw alone, bit for bit.
    let (best_model, th, best_spec) = resimulate(problem, &best.x, -best.eval.value)?;
    Ok(ArmOptimum {
        names: problem.params.iter().map(|p| p.name.clone()).collect(),
        start,
        start_x: x0,
        best_x: best.x,
        best_spec,
        best_model,
        best: th,
        evaluations,
        iterations: es.generation(),
        restarts: 0,
        stop: SearchStop::CmaEs(stop),
        gradients: 0,
        cost: None,
        hops: 0,
        hop_ranges: Vec::new(),
    })
}
