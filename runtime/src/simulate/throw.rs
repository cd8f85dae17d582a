//! One simulated throw, the thesis's way (Chapter 2, III): the arm from its initial pose
//! under an activation schedule, sampled at a fixed interval from dense output; at every
//! sample the range the ball would reach if released then; the release is the sample of
//! greatest range; the throw is unacceptable if before (or at) release a joint passes a
//! Table M3 angle limit or a muscle's torque passes its Table M3 limit (or anywhere in
//! the run, with the spec's `throw.limits_judged: WholeRun`).

use lanes::{F64s, Isa, Kernel};
use model_spec::{LimitsJudged, Model};
use rosenbrock::{IntegrationError, Rosenbrock};
use serde::Serialize;

use crate::model::dynamics::{
    hold_locked, initial_state, piece_at, ArmDynamics, ArmSystem, StructureMismatch, LANES,
};
use crate::model::kinematics::{projectile_range, Chain};
use crate::model::schedule::{model_pieces, MusclePhase, Piece, Schedule};

/// How much of the motion to keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Detail {
    /// Only the release and the limits: what a batch needs.
    Summary,
    /// Also the sampled trajectory, `per_interval` samples per release interval (finer
    /// sampling makes the analyses' integrals of power more accurate).
    Trajectory { per_interval: usize },
}

/// A Table M3 limit: of a joint's angle or of a muscle's torque.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Limit {
    /// The joint's smallest angle (`min_angle_rad`).
    MinAngle { joint: String },
    /// The joint's largest angle (`max_angle_rad`).
    MaxAngle { joint: String },
    /// The muscle's largest SEC + PEC torque (`torque_limit_nm`).
    Torque { muscle: String },
}

impl Limit {
    /// The unit of the limit and of its excess.
    pub fn unit(&self) -> &'static str {
        match self {
            Limit::MinAngle { .. } | Limit::MaxAngle { .. } => "rad",
            Limit::Torque { .. } => "N·m",
        }
    }
}

impl std::fmt::Display for Limit {
    /// `shoulder min_angle_rad`, `SE torque_limit_nm`: the joint or muscle and the spec
    /// field that holds the limit.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Limit::MinAngle { joint } => write!(f, "{joint} min_angle_rad"),
            Limit::MaxAngle { joint } => write!(f, "{joint} max_angle_rad"),
            Limit::Torque { muscle } => write!(f, "{muscle} torque_limit_nm"),
        }
    }
}

impl Serialize for Limit {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// Which Table M3 limit was passed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Violation {
    /// e.g. `shoulder min_angle_rad` or `SE torque_limit_nm`.
    pub limit: Limit,
    /// The limit's value (the limit's unit: rad or N·m).
    pub limit_value: f64,
    /// First sample past the limit (s).
    pub first_time_s: f64,
    /// Largest excess on the judged samples (the limit's unit, ≥ 0) and when (s).
    pub max_excess: f64,
    pub max_excess_time_s: f64,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} = {} passed at {:.3} s, by up to {:.4} {} (at {:.3} s)",
            self.limit,
            self.limit_value,
            self.first_time_s,
            self.max_excess,
            self.limit.unit(),
            self.max_excess_time_s
        )
    }
}

/// Integrator work for one throw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Work {
    pub steps_accepted: usize,
    pub steps_rejected: usize,
    pub rhs_evals: usize,
    pub jacobian_evals: usize,
    pub lu_factorizations: usize,
}

/// The work of two solves together (a throw and its gradient's solves).
impl std::ops::Add for Work {
    type Output = Work;
    fn add(self, o: Work) -> Work {
        Work {
            steps_accepted: self.steps_accepted + o.steps_accepted,
            steps_rejected: self.steps_rejected + o.steps_rejected,
            rhs_evals: self.rhs_evals + o.rhs_evals,
            jacobian_evals: self.jacobian_evals + o.jacobian_evals,
            lu_factorizations: self.lu_factorizations + o.lu_factorizations,
        }
    }
}

impl From<rosenbrock::Stats> for Work {
    fn from(s: rosenbrock::Stats) -> Self {
        Work {
            steps_accepted: s.accepted,
            steps_rejected: s.rejected,
            rhs_evals: s.rhs_evals,
            jacobian_evals: s.jacobian_evals,
            lu_factorizations: s.lu_factorizations,
        }
    }
}

/// The sampled motion: `states[k * dim .. (k + 1) * dim]` at `times_s[k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub dim: usize,
    pub times_s: Vec<f64>,
    pub states: Vec<f64>,
    /// The schedule's pieces the motion was integrated through: the analyses evaluate
    /// the muscles at a sample with the phases in force there.
    pub pieces: Vec<Piece>,
}

impl Trajectory {
    pub fn len(&self) -> usize {
        self.times_s.len()
    }
    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }
    #[inline]
    pub fn state(&self, k: usize) -> &[f64] {
        &self.states[k * self.dim..(k + 1) * self.dim]
    }
    /// The muscle phases in force at `t_s` (a piece boundary belongs to the later piece,
    /// as in [`ArmSystem::piece_at`]); `None` if the trajectory carries no pieces.
    pub fn phases_at(&self, t_s: f64) -> Option<&[MusclePhase]> {
        self.pieces
            .iter()
            .rev()
            .find(|p| p.start_s <= t_s)
            .or(self.pieces.first())
            .map(|p| p.muscles.as_slice())
    }
}

/// A simulated throw.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Throw {
    pub release_time_s: f64,
    /// Horizontal distance from the release point to the landing plane (m).
    pub range_m: f64,
    pub release_speed_m_s: f64,
    /// Above the horizontal (degrees).
    pub release_angle_deg: f64,
    /// Ball position at release, from the shoulder's position at t = 0 (m; the chain's
    /// origin unless the spec names a `shoulder_joint`).
    pub release_position_m: [f64; 2],
    pub release_velocity_m_s: [f64; 2],
    pub joint_angles_rad: Vec<f64>,
    pub joint_velocities_rad_s: Vec<f64>,
    pub acceptable: bool,
    /// Every limit passed on the judged samples (up to release, or in the whole run),
    /// earliest first.
    pub violations: Vec<Violation>,
    /// The greatest range came at the last sample: the throw may not have peaked yet.
    pub release_at_end: bool,
    /// Per muscle: the largest |torque| up to release (N·m) and when (s).
    pub peak_torque_nm: Vec<f64>,
    pub peak_torque_time_s: Vec<f64>,
    pub work: Work,
    #[serde(skip)]
    pub trajectory: Option<Trajectory>,
    /// Index of the release in the trajectory (when kept).
    #[serde(skip)]
    pub release_sample: usize,
}

/// Why a throw has no result.
#[derive(Debug, Clone, PartialEq)]
pub enum ThrowError {
    /// The integrator could not reach the end of the throw.
    Integration(IntegrationError),
    /// The integrator finished without delivering every sample asked for (s is when
    /// the throw ended).
    MissingSamples {
        got: usize,
        asked: usize,
        end_s: f64,
    },
    /// The integration succeeded, but the ball reaches the landing plane from no release
    /// sample (it is below the plane and never rises to it): the throw has no range. A
    /// consequence of the inputs, not a failure of the solver.
    NeverLands {
        end_s: f64,
        plane_below_shoulder_m: f64,
    },
    /// The spec's structure is not the one compiled into the binary.
    Structure(StructureMismatch),
    /// The lane integrator did not report the throw (a defect of the driver).
    Unfinished,
}

impl ThrowError {
    /// When the throw stopped (s).
    pub fn time_s(&self) -> f64 {
        match self {
            ThrowError::Integration(e) => e.t,
            ThrowError::MissingSamples { end_s, .. } | ThrowError::NeverLands { end_s, .. } => {
                *end_s
            }
            ThrowError::Structure(_) | ThrowError::Unfinished => 0.0,
        }
    }

    /// The inputs are at fault (a throw that cannot land, a spec of another structure),
    /// not the solver or the program.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            ThrowError::NeverLands { .. } | ThrowError::Structure(_)
        )
    }
}

impl std::fmt::Display for ThrowError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ThrowError::Integration(e) => {
                write!(f, "integration failed at t = {:.6} s: {e}", e.t)
            }
            ThrowError::MissingSamples { got, asked, end_s } => write!(
                f,
                "integration failed at t = {end_s:.6} s: the integrator returned {got} samples, {asked} were asked for"
            ),
            ThrowError::NeverLands {
                end_s,
                plane_below_shoulder_m,
            } => write!(
                f,
                "the ball reaches the landing plane from no release sample: up to {end_s} s the ball is below the plane {plane_below_shoulder_m} m below the shoulder (landing_plane_below_shoulder_m) and does not rise to it, so the throw has no range"
            ),
            ThrowError::Structure(e) => e.fmt(f),
            ThrowError::Unfinished => f.write_str("the lane integrator did not finish this throw"),
        }
    }
}

impl std::error::Error for ThrowError {}

impl From<IntegrationError> for ThrowError {
    fn from(e: IntegrationError) -> Self {
        ThrowError::Integration(e)
    }
}

impl From<StructureMismatch> for ThrowError {
    fn from(e: StructureMismatch) -> Self {
        ThrowError::Structure(e)
    }
}

/// The release sampling times 0, Δ, 2Δ, … up to the end of the throw, each subdivided
/// `per` times: the times [`simulate`] samples at (public so that other integrators can
/// sample a throw at exactly the same times and hand the result to [`judge`]).
pub fn sample_times(model: &Model, per: usize) -> Vec<f64> {
    // k / rate rather than k · dt, so that 1 ms samples are the nearest doubles to
    // 0.001·k (0.052, not 0.052000000000000005).
    let mut rate = per as f64 / model.sample_interval_s;
    if (rate - rate.round()).abs() < 1e-9 * rate {
        rate = rate.round();
    }
    let n = (model.end_time_s * rate + 1e-9).floor() as usize;
    (0..=n).map(|k| k as f64 / rate).collect()
}

/// The position (m, from the chain's origin) of the model's `shoulder_joint` at t = 0:
/// what the landing plane and the release position are measured from. The origin itself
/// (exactly zero) for the thesis's arm, whose shoulder is its first joint.
pub fn shoulder_origin(model: &Model, chain: &Chain) -> [f64; 2] {
    match model.shoulder_joint {
        0 => [0.0, 0.0],
        k => {
            chain
                .point(&initial_state(model), k - 1, chain.length_m[k - 1])
                .0
        }
    }
}

/// Simulate one throw of `model` under `schedule` with the equations `dynamics`.
pub fn simulate<D: ArmDynamics>(
    model: &Model,
    dynamics: D,
    schedule: &Schedule,
    solver: &Rosenbrock,
    detail: Detail,
) -> Result<Throw, ThrowError> {
    let per = match detail {
        Detail::Summary => 1,
        Detail::Trajectory { per_interval } => per_interval.max(1),
    };
    let times = sample_times(model, per);
    let dim = dynamics.dim();
    let mut system = ArmSystem::new(model, dynamics, model_pieces(model, schedule));
    let mut y = initial_state(model);
    let y0 = y.clone();
    let locked = model.segments.iter().any(|s| s.joint.locked);
    let mut states = Vec::with_capacity(times.len() * dim);
    let mut observe = |_: f64, y: &[f64]| {
        states.extend_from_slice(y);
        if locked {
            let at = states.len() - y.len();
            hold_locked(model, &y0, &mut states[at..]);
        }
    };
    let stats = D::integrate(
        &mut system,
        solver,
        &mut y,
        model.end_time_s,
        &times,
        &mut observe,
    )?;
    let keep = matches!(detail, Detail::Trajectory { .. });
    let traj = Trajectory {
        dim,
        times_s: times,
        states,
        // Only a kept trajectory needs them; a batch's summaries skip the copy.
        pieces: if keep {
            system.pieces().to_vec()
        } else {
            Vec::new()
        },
    };
    let mut throw = judge(model, &system.dynamics, system.pieces(), &traj, per)?;
    throw.work = stats.into();
    if keep {
        throw.trajectory = Some(traj);
    }
    Ok(throw)
}

/// The release search as a kernel ([`Isa::run`]): the candidate sample of greatest range
/// (the first, on ties), the ball's motion at `LANES` candidates at a time
/// ([`Chain::ball_lanes`], bit for bit as [`Chain::ball`]). Returns the sample and its
/// range (m); −∞ when no candidate lands.
struct Release<'a> {
    chain: &'a Chain,
    traj: &'a Trajectory,
    /// Every `per`-th sample is a candidate.
    per: usize,
    gravity_m_s2: f64,
    plane_below_m: f64,
}

impl Kernel for Release<'_> {
    type Output = (usize, f64);
    #[inline(always)]
    fn run(self) -> (usize, f64) {
        const L: usize = LANES;
        let traj = self.traj;
        let count = traj.len().div_ceil(self.per);
        let mut best = (0usize, f64::NEG_INFINITY);
        for first in (0..count).step_by(L) {
            let last = (first + L).min(count) - 1;
            let at = |l: usize| (first + l).min(last) * self.per;
            let (p, v) = self
                .chain
                .ball_lanes::<L>(|i| F64s::from_fn(|l| traj.state(at(l))[i]));
            for l in 0..=last - first {
                let r = projectile_range(
                    [p[0][l], p[1][l]],
                    [v[0][l], v[1][l]],
                    self.gravity_m_s2,
                    self.plane_below_m,
                );
                if r > best.1 {
                    best = (at(l), r);
                }
            }
        }
        best
    }
}

/// Release, range and limits of a sampled motion: the thesis's judgement of a throw.
/// Release candidates are every `per`-th sample (the spec's interval); `traj` must hold
/// the states at [`sample_times`]`(model, per)` of a motion integrated through `pieces`
/// (the muscle phases at each sample) with the equations `dynamics` (for the muscle
/// torques). [`simulate`] and the lane throws end with this, and so can a motion
/// integrated by another solver. The returned `work` is zero and `trajectory` `None`.
pub fn judge<D: ArmDynamics>(
    model: &Model,
    dynamics: &D,
    pieces: &[Piece],
    traj: &Trajectory,
    per: usize,
) -> Result<Throw, ThrowError> {
    if traj.states.len() != traj.times_s.len() * traj.dim || traj.is_empty() {
        return Err(ThrowError::MissingSamples {
            got: traj.states.len() / traj.dim.max(1),
            asked: traj.times_s.len(),
            end_s: model.end_time_s,
        });
    }
    let chain = Chain::from_model(model);
    let n = model.n_segments();
    let g = model.gravity_m_s2;
    // The landing plane and the release position are measured from the shoulder's
    // position at t = 0 (docs/model.md, "Where positions are measured from"): the chain's
    // origin unless the spec names another joint (an arm on a trunk), so that the plane
    // stays put while the trunk carries the shoulder.
    let shoulder = shoulder_origin(model, &chain);
    let plane = model.landing_plane_below_shoulder_m - shoulder[1];

    // Release: the candidate sample of greatest range (the first, on ties). The ball's
    // motion at 8 candidates at a time in SIMD lanes (`Chain::ball_lanes`, bit for bit
    // as `Chain::ball`).
    let (rk, range_m) = Isa::current().run(Release {
        chain: &chain,
        traj,
        per,
        gravity_m_s2: g,
        plane_below_m: plane,
    });
    // Every candidate's range is -inf: no release would land, so there is no release.
    if !range_m.is_finite() {
        return Err(ThrowError::NeverLands {
            end_s: model.end_time_s,
            plane_below_shoulder_m: model.landing_plane_below_shoulder_m,
        });
    }
    let last_candidate = ((traj.len() - 1) / per) * per;
    let y = traj.state(rk);
    let (pos, vel) = chain.ball(y);

    // Limits, at every release-grid sample up to and including release.
    let mut violations: Vec<Violation> = Vec::new();
    let mut note = |limit: Limit, limit_value: f64, t: f64, excess: f64| match violations
        .iter_mut()
        .find(|v| v.limit == limit)
    {
        Some(v) => {
            if excess > v.max_excess {
                v.max_excess = excess;
                v.max_excess_time_s = t;
            }
        }
        None => violations.push(Violation {
            limit,
            limit_value,
            first_time_s: t,
            max_excess: excess,
            max_excess_time_s: t,
        }),
    };
    let nm = model.n_muscles();
    let dim = traj.dim;
    // The torques at every release-grid sample up to release (or to the end of the run,
    // as `model.limits_judged` says), in one call (SIMD lanes for the generated arm).
    let judged_to = match model.limits_judged {
        LimitsJudged::UpToRelease => rk,
        LimitsJudged::WholeRun => traj.len() - 1,
    };
    let grid: Vec<usize> = (0..=judged_to).step_by(per).collect();
    let times: Vec<f64> = grid.iter().map(|&k| traj.times_s[k]).collect();
    // Every sample is on the grid unless finer ones were kept: then a copy of the grid's.
    let states: std::borrow::Cow<[f64]> = if per == 1 {
        std::borrow::Cow::Borrowed(&traj.states[..grid.len() * dim])
    } else {
        let mut states = Vec::with_capacity(grid.len() * dim);
        for &k in &grid {
            states.extend_from_slice(traj.state(k));
        }
        std::borrow::Cow::Owned(states)
    };
    let phases: Vec<&[MusclePhase]> = times
        .iter()
        .map(|&t| pieces[piece_at(pieces, t)].muscles.as_slice())
        .collect();
    let mut torques = vec![0.0; grid.len() * nm];
    dynamics.muscle_torques_at(&times, &states, &phases, &mut torques);
    let mut peak = vec![(0.0f64, 0.0f64); nm];
    // The peak torques are reported up to release whatever the limits are judged on.
    // On the release grid only (every `per`-th sample), as the thesis checks its 1 ms
    // samples: a throw is judged the same whether or not finer samples were kept for
    // the analyses, so `throw` and `batch` agree.
    for (g, &k) in grid.iter().enumerate() {
        let t = traj.times_s[k];
        let y = traj.state(k);
        for (j, s) in model.segments.iter().enumerate() {
            let (lo, hi) = (s.joint.min_angle_rad, s.joint.max_angle_rad);
            if y[j] < lo {
                let joint = s.joint.name.clone();
                note(Limit::MinAngle { joint }, lo, t, lo - y[j]);
            } else if y[j] > hi {
                let joint = s.joint.name.clone();
                note(Limit::MaxAngle { joint }, hi, t, y[j] - hi);
            }
        }
        let torque = &torques[g * nm..(g + 1) * nm];
        for (i, mu) in model.muscles.iter().enumerate() {
            let m = torque[i].abs();
            if m > peak[i].0 && k <= rk {
                peak[i] = (m, t);
            }
            if m > mu.torque_limit_nm {
                note(
                    Limit::Torque {
                        muscle: mu.name.clone(),
                    },
                    mu.torque_limit_nm,
                    t,
                    m - mu.torque_limit_nm,
                );
            }
        }
    }
    violations.sort_by(|a, b| a.first_time_s.total_cmp(&b.first_time_s));

    Ok(Throw {
        release_time_s: traj.times_s[rk],
        range_m,
        // IEEE operations and a portable atan2 (libm, musl's): glibc's hypot and atan2
        // pick an implementation by CPU and could differ in the last bit between nodes.
        release_speed_m_s: (vel[0] * vel[0] + vel[1] * vel[1]).sqrt(),
        release_angle_deg: libm::atan2(vel[1], vel[0]).to_degrees(),
        release_position_m: if model.shoulder_joint == 0 {
            pos
        } else {
            [pos[0] - shoulder[0], pos[1] - shoulder[1]]
        },
        release_velocity_m_s: vel,
        joint_angles_rad: y[..n].to_vec(),
        joint_velocities_rad_s: y[n..2 * n].to_vec(),
        acceptable: violations.is_empty(),
        violations,
        release_at_end: rk == last_candidate,
        peak_torque_nm: peak.iter().map(|p| p.0).collect(),
        peak_torque_time_s: peak.iter().map(|p| p.1).collect(),
        work: Work::default(),
        trajectory: None,
        release_sample: rk,
    })
}
