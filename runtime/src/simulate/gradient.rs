//! A throw with the exact derivative of its range with respect to every on and off time
//! of its schedule (docs/gradients.md).
//!
//! The schedule's times are seeded as dual numbers ([`lanes::Dual`]); the pieces they cut
//! carry the derivatives of their boundaries and phase coefficients
//! ([`pieces_over`]); the generated equations evaluated over dual numbers give f, its
//! Jacobian and ∂f/∂t with their derivatives; and
//! `rosenbrock::Rosenbrock::integrate_sensitivities` carries the state's derivatives
//! through the discrete Rosenbrock scheme, with the jump terms of the moving piece
//! boundaries. At the release sample the chain rule through the ball's position and
//! velocity and the projectile's range gives d range / d time.
//!
//! The derivatives take part in the step control ([`TIME_SCALE_S`]; with the values
//! alone choosing the steps they are the exact derivatives of the computed throw but can
//! be far from the derivatives of the exact one, docs/gradients.md), so the
//! differentiated solve takes its own steps; the throw reported beside the gradient is
//! the plain one ([`crate::simulate::throw::simulate`]), run as well.
//!
//! A number of the spec (`--wrt muscles.SE.mmax_nm`, [`SpecNumber`]) is one more
//! direction: the generated parameters it moves are seeded as dual numbers
//! ([`DualDynamics::seeded`]), so ∂f/∂p and its Jacobian's derivative come from the same
//! generated code, and the sensitivities carry it as they carry a time.
//!
//! Up to [`MAX_DIRECTIONS`] directions are differentiated in one solve (dual numbers of
//! 4, 9 or 16 directions, the smallest that fits); more take one solve per 16.

use std::path::Path;

use lanes::{Dual, Real};
use model_spec::{ArmSpec, LimitsJudged, Model};
use rosenbrock::{Rosenbrock, SensitivityControl};
use serde::Serialize;

use crate::model::dynamics::{
    hold_locked, initial_state, piece_at, reset_cc_over, DualArmSystem, DualDynamics, ParamSeed,
};
use crate::model::kinematics::{projectile_range_gradient, Chain};
use crate::model::schedule::{pieces_over, MusclePhase, Schedule, TimedActivation};
use crate::simulate::throw::{
    judge, sample_times, shoulder_origin, simulate, Detail, Limit, Throw, ThrowError, Trajectory,
};

/// Schedule times differentiated in one solve, at most.
pub const MAX_DIRECTIONS: usize = 16;

/// A typical change of a schedule time (s), the parameter scale of the derivatives' error
/// in the step control (`SensitivityControl::Included`): the error of `0.01 s · ∂y/∂t_on`
/// is weighted as the state's own. 10 ms is the order of the thesis's timing grids (5 to
/// 25 ms) and of the activation's rise (τa = 5 ms). Measured on the bundled arm with a
/// random schedule (docs/gradients.md): at rtol 1e-6 the worst time's derivative was
/// 3.6e-4 (relative) from the converged one with 10 ms and 8.1e-4 with 1 ms; with the
/// values alone choosing the steps, d range/d EE.on_s came out −1042 m/s against +30.3.
pub const TIME_SCALE_S: f64 = 0.01;

/// A typical change of a spec number as a fraction of its value, the parameter scale of
/// its derivatives' error in the step control, as [`TIME_SCALE_S`] is a time's: 1 %, the
/// smallest of the thesis's levels in Chapter 5 (±1 to 15 %).
pub const SPEC_SCALE_FRACTION: f64 = 0.01;

/// A number of the spec the range is differentiated with respect to (`--wrt PATH`), and
/// the parameters of the equations it moves ([`spec_number`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SpecNumber {
    /// As `--set` names it: `muscles.SE.mmax_nm`.
    pub path: String,
    /// Its value in the spec, in the spec's unit (`sexm_deg` in degrees).
    pub value: f64,
    /// (field of the generated `Params`, d field / d number): a number in degrees moves
    /// its radian field by π/180.
    pub moves: Vec<(usize, f64)>,
}

/// d range / d number for one [`SpecNumber`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpecDerivative {
    /// As given: `muscles.SE.mmax_nm`.
    pub path: String,
    /// Its value in the spec.
    pub value: f64,
    /// d range_m / d number (m per the number's unit); `None` where the plain throw
    /// releases at another sample than the differentiated solve.
    pub d_range: Option<f64>,
    /// d range_m / d number of the release sample the differentiated solve chose. Not in
    /// the `--json` output.
    #[serde(skip)]
    pub d_range_followed: f64,
}

/// What a throw's gradient holds fixed outside the equations of motion, as named
/// groups of numbers: a spec number that changes any of them cannot be differentiated
/// by seeding the equations' parameters alone.
fn held_fixed(m: &Model) -> Vec<(&'static str, Vec<f64>)> {
    let chain = Chain::from_model(m);
    let mut geometry = chain.length_m.clone();
    geometry.extend([
        chain.ball_m,
        chain.gravity_m_s2,
        m.shoulder_joint as f64,
        m.landing_plane_below_shoulder_m,
    ]);
    let angle_limits = m
        .segments
        .iter()
        .flat_map(|s| [s.joint.min_angle_rad, s.joint.max_angle_rad])
        .collect();
    let frames = m
        .muscles
        .iter()
        .flat_map(|mu| {
            let mut v = vec![mu.joint as f64, mu.action_sign()];
            v.extend(mu.crossings.iter().flat_map(|c| [c.joint as f64, c.ratio]));
            v
        })
        .collect();
    let schedule = m
        .schedule
        .iter()
        .flat_map(|acts| {
            acts.iter()
                .flat_map(|a| [a.on_s, a.off_s.unwrap_or(f64::INFINITY), a.level])
        })
        .collect();
    vec![
        ("the initial state", initial_state(m)),
        (
            "the release's kinematics (segment lengths, ball, gravity, landing plane)",
            geometry,
        ),
        ("the joint angle limits", angle_limits),
        (
            "the muscle torque limits",
            m.muscles.iter().map(|mu| mu.torque_limit_nm).collect(),
        ),
        ("the joints the muscles cross and their ratios", frames),
        (
            "the activation's time constants and passive threshold",
            vec![
                m.rise_time_constant_s,
                m.decay_time_constant_s,
                m.regularisation.passive_below_activation,
            ],
        ),
        ("the schedule", schedule),
        (
            "the sampling and the end of the throw",
            vec![m.sample_interval_s, m.end_time_s],
        ),
    ]
}

/// The spec number at `path` (as `--set` names it) as a direction of the equations'
/// parameters: which generated `Params` fields it moves and by how much per unit, read
/// from the models of `spec` with the number moved one and two steps (the conversion from
/// spec to `Params` is linear, units and all; checked). Refused, with the reason, when the
/// number is not one, when it also changes what the gradient holds fixed outside the
/// equations (the initial state, the release's kinematics, the limits, the schedule:
/// `held_fixed`), or when it moves no parameter. `file` names the spec in messages.
pub fn spec_number<D: DualDynamics>(
    spec: &ArmSpec,
    file: &Path,
    dynamics: &D,
    path: &str,
) -> Result<SpecNumber, WrtError> {
    let why = |reason: String| WrtError {
        path: path.to_string(),
        reason,
    };
    let value = model_spec::get_number(spec, path).map_err(|e| why(e.reason))?;
    let at = |x: f64| -> Result<Model, WrtError> {
        let mut s = spec.clone();
        model_spec::apply_override(&mut s, &format!("{path}={x:?}"))
            .map_err(|e| why(e.to_string()))?;
        model_spec::check(&s, file).map_err(|e| why(e.to_string()))
    };
    let base = at(value)?;
    // A step small against the value and large against its rounding; away from a bound
    // (a value of 0 that must stay non-negative) by stepping up first.
    let h = 1e-3 * value.abs().max(1.0);
    let (one, two, h) = match (at(value + h), at(value + 2.0 * h)) {
        (Ok(a), Ok(b)) => (a, b, h),
        _ => (at(value - h)?, at(value - 2.0 * h)?, -h),
    };
    let fixed = held_fixed(&base);
    for model in [&one, &two] {
        for ((what, a), (_, b)) in fixed.iter().zip(held_fixed(model)) {
            if *a != b {
                return Err(why(format!(
                    "it also changes {what}, which the gradient holds fixed: only a number \
                     that enters the equations of motion alone can be differentiated"
                )));
            }
        }
    }
    let p0 = dynamics.param_values_of(&base);
    let p1 = dynamics.param_values_of(&one);
    let p2 = dynamics.param_values_of(&two);
    let names = dynamics.param_names();
    let mut moves = Vec::new();
    for k in 0..p0.len() {
        let (d1, d2) = (p1[k] - p0[k], p2[k] - p1[k]);
        if d1 == 0.0 && d2 == 0.0 {
            continue;
        }
        if (d2 - d1).abs() > 1e-9 * d1.abs().max(d2.abs()) {
            return Err(why(format!(
                "the equations' parameter {} is not linear in it",
                names[k]
            )));
        }
        moves.push((k, d1 / h));
    }
    if moves.is_empty() {
        return Err(why("it moves none of the equations' parameters".into()));
    }
    Ok(SpecNumber {
        path: path.to_string(),
        value,
        moves,
    })
}

/// Why a spec number cannot be a direction of the gradient (`--wrt PATH`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WrtError {
    /// As given.
    pub path: String,
    /// Why, e.g. `no field foo` or `it also changes the initial state, …`.
    pub reason: String,
}

impl std::fmt::Display for WrtError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "--wrt {}: {}", self.path, self.reason)
    }
}

impl std::error::Error for WrtError {}

/// One direction of a differentiated solve: a schedule time, or a spec number.
#[derive(Debug, Clone, Copy)]
enum Direction<'a> {
    Time(ScheduleTime),
    Spec(&'a SpecNumber),
}

/// How the differentiated solve chooses its steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GradientSteps {
    /// The derivatives in the error norm, each time scaled by [`TIME_SCALE_S`]: an
    /// accurate gradient (the default).
    #[default]
    Controlled,
    /// The values alone: the plain throw's steps, bit for bit, and the exact derivative of
    /// that computed throw, which at a loose tolerance can be far from the derivative of
    /// the exact throw.
    ValuesOnly,
}

/// Which time of an activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeKind {
    /// `on_s`.
    On,
    /// `off_s`.
    Off,
}

/// One on or off time of a schedule: of activation `activation` (from 0) of muscle
/// `muscle` (the model's order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScheduleTime {
    pub muscle: usize,
    pub activation: usize,
    pub kind: TimeKind,
}

impl ScheduleTime {
    /// The name experiment files use: `SE.on_s`, `SF.off_s`, `SF[1].on_s`.
    pub fn key(&self, model: &Model) -> String {
        let name = &model.muscles[self.muscle].name;
        let which = match self.kind {
            TimeKind::On => "on_s",
            TimeKind::Off => "off_s",
        };
        if self.activation == 0 {
            format!("{name}.{which}")
        } else {
            format!("{name}[{}].{which}", self.activation)
        }
    }

    /// Its value in `schedule` (s).
    pub fn value(&self, schedule: &Schedule) -> f64 {
        let a = &schedule[self.muscle][self.activation];
        match self.kind {
            TimeKind::On => a.on_s,
            TimeKind::Off => a.off_s.expect("an off time that exists"),
        }
    }

    /// `schedule` with this time set to `x` (s).
    pub fn set(&self, schedule: &mut Schedule, x: f64) {
        let a = &mut schedule[self.muscle][self.activation];
        match self.kind {
            TimeKind::On => a.on_s = x,
            TimeKind::Off => a.off_s = Some(x),
        }
    }
}

/// Every on and off time of `schedule`, muscle by muscle, activation by activation.
pub fn schedule_times(schedule: &Schedule) -> Vec<ScheduleTime> {
    let mut out = Vec::new();
    for (muscle, acts) in schedule.iter().enumerate() {
        for (activation, a) in acts.iter().enumerate() {
            out.push(ScheduleTime {
                muscle,
                activation,
                kind: TimeKind::On,
            });
            if a.off_s.is_some() {
                out.push(ScheduleTime {
                    muscle,
                    activation,
                    kind: TimeKind::Off,
                });
            }
        }
    }
    out
}

/// d range / d time for one schedule time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimeDerivative {
    /// As in experiment files: `SE.on_s`.
    pub name: String,
    /// The time (s).
    pub value_s: f64,
    /// d range_m / d time (m/s); `None` where the range is not differentiable in it (see
    /// `why_not`).
    pub d_range_m_per_s: Option<f64>,
    /// The derivative is the right one: a first onset at t = 0, which can only move later
    /// (the muscle is then passive from 0 until it comes on).
    pub one_sided: bool,
    /// Why there is no derivative: the time is at the start or past the end of the throw
    /// (only a one-sided change exists), or coincides with another event of the schedule.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub why_not: Option<&'static str>,
    /// d range_m / d time (m/s) of the release sample the differentiated solve chose,
    /// given also where `d_range_m_per_s` is `None`: at a kink it is the derivative of the
    /// branch the throw is on (of a first onset at 0, the right one), which a gradient
    /// search can still follow. Not in the `--json` output.
    #[serde(skip)]
    pub d_range_followed_m_per_s: f64,
}

/// How far a throw stays from one Table M3 limit, and how that changes with the times.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitMargin {
    pub limit: Limit,
    /// The smallest distance to the limit over the judged samples (up to release, or the
    /// whole run as the spec's `limits_judged` says), in the limit's unit (rad, N·m):
    /// negative where the limit is passed.
    pub margin: f64,
    /// The sample where it is smallest (s).
    pub at_s: f64,
    /// d margin / d time at that sample, one per time of [`schedule_times`] (unit per s),
    /// then d margin / d number per spec number asked for (`--wrt`).
    pub gradient: Vec<f64>,
}

/// A throw and the derivatives of its range.
#[derive(Debug, Clone)]
pub struct ThrowGradient {
    /// The plain throw ([`crate::simulate::throw::simulate`]).
    pub throw: Throw,
    /// One per time of [`schedule_times`], in that order.
    pub times: Vec<TimeDerivative>,
    /// One per spec number asked for (`--wrt`), in that order.
    pub wrt: Vec<SpecDerivative>,
    /// One per Table M3 limit: each joint's two angle limits (proximal to distal), then
    /// each muscle's torque limit. From the (first) differentiated solve's samples.
    pub margins: Vec<LimitMargin>,
    /// Differentiated solves run (one per [`MAX_DIRECTIONS`] times), and their work.
    pub solves: usize,
    pub work: crate::simulate::throw::Work,
}

/// Why a time has no two-sided derivative, if it has none.
fn not_differentiable(t: &ScheduleTime, schedule: &Schedule, end_s: f64) -> Option<&'static str> {
    let x = t.value(schedule);
    if is_onset_at_start(t, schedule) {
        // One-sided, computed (`initial_jump`).
        return None;
    }
    if x <= 0.0 {
        return Some("at the start of the throw: only a later time exists");
    }
    if x >= end_s {
        return Some("at or after the end of the throw: it changes nothing");
    }
    let coincides = schedule_times(schedule)
        .iter()
        .filter(|o| *o != t)
        .any(|o| o.value(schedule) == x);
    coincides.then_some("coincides with another on or off time: a kink")
}

/// A muscle's first onset at t = 0: it can only move later, and the derivative is the
/// right one (the muscle passive from 0 to the onset).
fn is_onset_at_start(t: &ScheduleTime, schedule: &Schedule) -> bool {
    t.kind == TimeKind::On && t.activation == 0 && t.value(schedule) == 0.0
}

/// Simulates one throw of `model` under `schedule` and differentiates its range with
/// respect to every on and off time (module docs). Fails as the plain throw fails.
pub fn simulate_with_gradient<D: DualDynamics + Clone>(
    model: &Model,
    dynamics: D,
    schedule: &Schedule,
    solver: &Rosenbrock,
    steps: GradientSteps,
    wrt: &[SpecNumber],
) -> Result<ThrowGradient, ThrowError> {
    let throw = simulate(model, dynamics.clone(), schedule, solver, Detail::Summary)?;
    gradient_of(model, dynamics, schedule, solver, steps, wrt, throw)
}

/// [`simulate_with_gradient`] for a plain throw already simulated: `throw` must be
/// [`simulate`]'s result for the same `model`, `dynamics`, `schedule` and `solver` (at
/// any detail); it is returned in [`ThrowGradient::throw`] as it is.
pub fn gradient_of<D: DualDynamics + Clone>(
    model: &Model,
    dynamics: D,
    schedule: &Schedule,
    solver: &Rosenbrock,
    steps: GradientSteps,
    wrt: &[SpecNumber],
    throw: Throw,
) -> Result<ThrowGradient, ThrowError> {
    let params = schedule_times(schedule);
    let directions: Vec<Direction> = params
        .iter()
        .map(|&t| Direction::Time(t))
        .chain(wrt.iter().map(Direction::Spec))
        .collect();
    let mut d_range: Vec<Option<f64>> = Vec::with_capacity(directions.len());
    let mut followed: Vec<f64> = Vec::with_capacity(directions.len());
    let mut work = crate::simulate::throw::Work::default();
    let mut solves = 0;
    let mut margins: Vec<LimitMargin> = Vec::new();
    for chunk in directions.chunks(MAX_DIRECTIONS) {
        // Dual numbers of 4, 9 or 16 directions: the thesis's nine times fill the middle one.
        let c = match chunk.len() {
            1..=4 => chunk_gradient::<D, 4>(model, &dynamics, schedule, chunk, solver, steps)?,
            5..=9 => chunk_gradient::<D, 9>(model, &dynamics, schedule, chunk, solver, steps)?,
            _ => chunk_gradient::<D, 16>(model, &dynamics, schedule, chunk, solver, steps)?,
        };
        // The derivative is that of the differentiated solve's release sample; if the
        // plain throw releases at another, the range is not differentiable here.
        let same = c.release_sample == throw.release_sample;
        followed.extend_from_slice(&c.d_range);
        d_range.extend(c.d_range.into_iter().map(|x| same.then_some(x)));
        if margins.is_empty() {
            margins = c.margins;
        } else {
            for (all, chunk) in margins.iter_mut().zip(c.margins) {
                all.gradient.extend(chunk.gradient);
            }
        }
        work = work + c.work;
        solves += 1;
    }
    let times = params
        .iter()
        .zip(&d_range)
        .zip(&followed)
        .map(|((t, &d), &followed)| {
            let why_not = not_differentiable(t, schedule, model.end_time_s).or(match d {
                None => Some("the release moves to another sample within the tolerance"),
                Some(_) => None,
            });
            TimeDerivative {
                name: t.key(model),
                value_s: t.value(schedule),
                d_range_m_per_s: if why_not.is_none() { d } else { None },
                one_sided: is_onset_at_start(t, schedule),
                why_not,
                d_range_followed_m_per_s: followed,
            }
        })
        .collect();
    let wrt = wrt
        .iter()
        .zip(&d_range[params.len()..])
        .zip(&followed[params.len()..])
        .map(|((n, &d), &followed)| SpecDerivative {
            path: n.path.clone(),
            value: n.value,
            d_range: d,
            d_range_followed: followed,
        })
        .collect();
    Ok(ThrowGradient {
        throw,
        times,
        wrt,
        margins,
        solves,
        work,
    })
}

/// What one differentiated solve gives for the directions of its chunk.
struct Chunk {
    /// Its release sample.
    release_sample: usize,
    /// d range / d direction, per direction of the chunk.
    d_range: Vec<f64>,
    work: crate::simulate::throw::Work,
    /// The limits' margins, with their derivatives per direction of the chunk.
    margins: Vec<LimitMargin>,
}

/// The differentiated solve for the directions of `chunk` (at most `P`).
fn chunk_gradient<D: DualDynamics + Clone, const P: usize>(
    model: &Model,
    dynamics: &D,
    schedule: &Schedule,
    chunk: &[Direction],
    solver: &Rosenbrock,
    steps: GradientSteps,
) -> Result<Chunk, ThrowError> {
    let seed = |t: ScheduleTime, x: f64| match chunk
        .iter()
        .position(|p| matches!(p, Direction::Time(q) if *q == t))
    {
        Some(k) => Dual::<P>::variable(x, k),
        None => Dual::constant(x),
    };
    let timed: Vec<Vec<TimedActivation<Dual<P>>>> = schedule
        .iter()
        .enumerate()
        .map(|(muscle, acts)| {
            acts.iter()
                .enumerate()
                .map(|(activation, a)| {
                    let at = |kind| ScheduleTime {
                        muscle,
                        activation,
                        kind,
                    };
                    TimedActivation {
                        on_s: seed(at(TimeKind::On), a.on_s),
                        off_s: a.off_s.map(|x| seed(at(TimeKind::Off), x)),
                        level: a.level,
                    }
                })
                .collect()
        })
        .collect();
    let param_seeds: Vec<ParamSeed> = chunk
        .iter()
        .enumerate()
        .flat_map(|(direction, d)| match d {
            Direction::Spec(n) => n
                .moves
                .iter()
                .map(|&(param, scale)| ParamSeed {
                    param,
                    direction,
                    scale,
                })
                .collect(),
            Direction::Time(_) => Vec::new(),
        })
        .collect();
    let control = match steps {
        GradientSteps::Controlled => SensitivityControl::Included {
            parameter_scale: std::array::from_fn(|k| match chunk.get(k) {
                Some(Direction::Time(_)) => TIME_SCALE_S,
                // 1 % of the value, or of one unit where the value is 0.
                Some(Direction::Spec(n)) if n.value != 0.0 => SPEC_SCALE_FRACTION * n.value.abs(),
                Some(Direction::Spec(_)) => SPEC_SCALE_FRACTION,
                None => 0.0,
            }),
        },
        GradientSteps::ValuesOnly => SensitivityControl::ValuesOnly,
    };
    // Directions of first onsets at t = 0, and their muscles.
    let at_start: Vec<(usize, usize)> = chunk
        .iter()
        .enumerate()
        .filter_map(|(k, d)| match d {
            Direction::Time(t) if is_onset_at_start(t, schedule) => Some((k, t.muscle)),
            _ => None,
        })
        .collect();
    let (throw, d, mut margins) = differentiated_throw(
        model,
        dynamics.clone(),
        &timed,
        &param_seeds,
        &at_start,
        solver,
        control,
    )?;
    for m in &mut margins {
        m.gradient.truncate(chunk.len());
    }
    Ok(Chunk {
        release_sample: throw.release_sample,
        d_range: d[..chunk.len()].to_vec(),
        work: throw.work,
        margins,
    })
}

/// One differentiated solve: the throw, judged on the values, d range / d p along the `P`
/// seeded directions at its release sample, and the limits' margins with theirs.
/// `param_seeds`: the directions of the equations' parameters; `at_start`: (direction,
/// muscle) of first onsets at t = 0 ([`initial_jump`]).
fn differentiated_throw<D: DualDynamics, const P: usize>(
    model: &Model,
    dynamics: D,
    timed: &[Vec<TimedActivation<Dual<P>>>],
    param_seeds: &[ParamSeed],
    at_start: &[(usize, usize)],
    solver: &Rosenbrock,
    control: SensitivityControl<P>,
) -> Result<(Throw, [f64; P], Vec<LimitMargin>), ThrowError> {
    let pieces = pieces_over(
        timed,
        model.end_time_s,
        model.rise_time_constant_s,
        model.decay_time_constant_s,
        model.regularisation.passive_below_activation,
    );
    let times = sample_times(model, 1);
    let dim = dynamics.dim();
    let mut system = DualArmSystem::new(model, dynamics, pieces);
    system.seed_params(param_seeds);
    let y0 = initial_state(model);
    let mut y: Vec<Dual<P>> = y0.iter().map(|&x| Dual::constant(x)).collect();
    for &(k, muscle) in at_start {
        let jump = initial_jump(model, &system, &y0, muscle);
        system.add_start_jump(k, jump);
    }
    let mut samples: Vec<Dual<P>> = Vec::with_capacity(times.len() * dim);
    let mut observe = |_: f64, y: &[Dual<P>]| {
        let at = samples.len();
        samples.extend_from_slice(y);
        // Locked joints at their exact angle and at rest, as the plain throw's samples.
        hold_locked(model, &y0, &mut samples[at..]);
    };
    let stats = D::integrate_dual(
        control,
        &mut system,
        solver,
        &mut y,
        model.end_time_s,
        &times,
        &mut observe,
    )?;
    let traj = Trajectory {
        dim,
        times_s: times,
        states: samples.iter().map(|d| d.re).collect(),
        pieces: Vec::new(),
    };
    let mut throw = judge(
        model,
        &system.plain.dynamics,
        system.plain.pieces(),
        &traj,
        1,
    )?;
    throw.work = stats.into();

    // d range = ∂r/∂pos · dpos + ∂r/∂vel · dvel at the release sample.
    let chain = Chain::from_model(model);
    let shoulder = shoulder_origin(model, &chain);
    let plane = model.landing_plane_below_shoulder_m - shoulder[1];
    let rk = throw.release_sample;
    let s = &samples[rk * dim..(rk + 1) * dim];
    let (p, v) = chain.ball_over(|i| s[i]);
    let (dp, dv) = projectile_range_gradient(
        [p[0].re, p[1].re],
        [v[0].re, v[1].re],
        model.gravity_m_s2,
        plane,
    );
    let d = std::array::from_fn(|k| {
        dp[0] * p[0].eps[k] + dp[1] * p[1].eps[k] + dv[0] * v[0].eps[k] + dv[1] * v[1].eps[k]
    });
    let margins = limit_margins(model, &system, &traj.times_s, &samples, rk);
    Ok((throw, d, margins))
}

/// `∂y(0⁺)/∂τ` for a first onset of `muscle` at τ = 0, moved later: the jump term of a
/// breakpoint at the start, `g_y f⁻ − f⁺`, with `f⁻` the first piece's equations with
/// that muscle passive, `f⁺` as they are, and `g` its CC reset at the onset (the start's
/// state already has zero SEC stretch, so `g` leaves it, not its derivatives, alone).
fn initial_jump<D: DualDynamics, const P: usize>(
    model: &Model,
    system: &DualArmSystem<D, P>,
    y0: &[f64],
    muscle: usize,
) -> Vec<f64> {
    let dim = y0.len();
    let first = &system.plain.pieces()[0];
    let mut f_plus = vec![0.0; dim];
    system
        .plain
        .dynamics
        .rhs(0.0, y0, &first.muscles, &mut f_plus);
    let mut passive = first.muscles.clone();
    passive[muscle] = MusclePhase::PASSIVE;
    let mut f_minus = vec![0.0; dim];
    system.plain.dynamics.rhs(0.0, y0, &passive, &mut f_minus);
    // g_y f⁻ as the derivative of the reset along f⁻.
    let mut along: Vec<Dual<1>> = y0
        .iter()
        .zip(&f_minus)
        .map(|(&x, &f)| Dual::new(x, [f]))
        .collect();
    let mut reset = vec![false; model.n_muscles()];
    reset[muscle] = true;
    reset_cc_over(&model.muscles, &reset, &mut along);
    along
        .iter()
        .zip(&f_plus)
        .map(|(g, f)| g.eps[0] - f)
        .collect()
}

/// Each Table M3 limit's margin over the judged samples, at the sample where it is
/// smallest, with its derivatives there: a joint's angle itself (rad), a muscle's
/// |SEC + PEC torque| (N·m) from the equations over dual numbers.
fn limit_margins<D: DualDynamics, const P: usize>(
    model: &Model,
    system: &DualArmSystem<D, P>,
    times: &[f64],
    samples: &[Dual<P>],
    release: usize,
) -> Vec<LimitMargin> {
    let dim = system.plain.dynamics.dim();
    let judged = match model.limits_judged {
        LimitsJudged::UpToRelease => release + 1,
        LimitsJudged::WholeRun => times.len(),
    };
    // (margin, sample, its derivatives) per limit, the smallest so far.
    let tightest = |limit: Limit, margins: &mut dyn Iterator<Item = (usize, Dual<P>)>| {
        let (k, m) = margins
            .fold(None, |best: Option<(usize, Dual<P>)>, (k, m)| match best {
                Some((_, b)) if b.re <= m.re => best,
                _ => Some((k, m)),
            })
            .expect("a throw has samples");
        LimitMargin {
            limit,
            margin: m.re,
            at_s: times[k],
            gradient: m.eps.to_vec(),
        }
    };
    let mut out = Vec::new();
    for (j, s) in model.segments.iter().enumerate() {
        let (lo, hi) = (s.joint.min_angle_rad, s.joint.max_angle_rad);
        let joint = s.joint.name.clone();
        let angle = |k: usize| samples[k * dim + j];
        out.push(tightest(
            Limit::MinAngle {
                joint: joint.clone(),
            },
            &mut (0..judged).map(|k| (k, angle(k) - lo)),
        ));
        out.push(tightest(
            Limit::MaxAngle { joint },
            &mut (0..judged).map(|k| (k, hi - angle(k))),
        ));
    }
    let nm = model.n_muscles();
    let plain = system.plain.pieces();
    let mut torques = vec![Dual::<P>::default(); judged * nm];
    for k in 0..judged {
        let phases = &system.dual_pieces()[piece_at(plain, times[k])].muscles;
        system.muscle_torques_dual(
            times[k],
            &samples[k * dim..(k + 1) * dim],
            phases,
            &mut torques[k * nm..(k + 1) * nm],
        );
    }
    for (i, mu) in model.muscles.iter().enumerate() {
        let limit = mu.torque_limit_nm;
        out.push(tightest(
            Limit::Torque {
                muscle: mu.name.clone(),
            },
            &mut (0..judged).map(|k| (k, -torques[k * nm + i].abs() + limit)),
        ));
    }
    out
}
