//! An arm model as a piecewise-smooth ODE system.
//!
//! [`ArmDynamics`] is what the generated model and the hand-written reference both
//! provide: f, ∂f/∂y and ∂f/∂t for one piece's muscle phases. [`ArmSystem`] wraps either
//! with a schedule's pieces and implements [`rosenbrock::System`]: it lists the piece
//! boundaries as breakpoints and, on entering a piece, switches phases and resets the CC
//! angles the schedule says to reset.

use lanes::{Dual, Real, Scalar};
use model_spec::{Model, Muscle};

use crate::model::schedule::{MusclePhase, Piece};

/// Why a run-time model cannot drive the compiled equations.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StructureMismatch {
    pub compiled: String,
    pub given: String,
}

impl std::fmt::Display for StructureMismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the spec's structure differs from the one this binary was generated from.\n  \
             compiled: {}\n  spec:     {}\n\
             Numbers can change at run time, structure cannot: rebuild with \
             THROWSIM_SPEC=<path to the spec> cargo build --release",
            self.compiled, self.given
        )
    }
}

impl std::error::Error for StructureMismatch {}

/// Throws (or instants) evaluated at once in SIMD lanes wherever the runtime batches
/// them: measured fastest on the development machine (docs/performance.md).
pub const LANES: usize = 8;

/// Equations of motion of an arm of `n_joints` joints and `n_muscles` muscles, with the
/// state layout of docs/model.md: (θ, θ̇, c), dim = 2·n_joints + n_muscles.
pub trait ArmDynamics {
    fn n_joints(&self) -> usize;
    fn n_muscles(&self) -> usize;
    fn dim(&self) -> usize {
        2 * self.n_joints() + self.n_muscles()
    }
    /// Index of each muscle's own joint (the first it crosses).
    fn muscle_joint(&self, m: usize) -> usize;
    /// +1 agonist, −1 antagonist.
    fn muscle_sign(&self, m: usize) -> f64;

    /// dy = f(t, y) with the muscles in `phases` (one per muscle).
    fn rhs(&self, t: f64, y: &[f64], phases: &[MusclePhase], dy: &mut [f64]);
    /// ∂f/∂y, column-major dim × dim. `jac` arrives zeroed (as `rosenbrock::System`'s):
    /// a model may write only its structural non-zeros.
    fn jacobian(&self, t: f64, y: &[f64], phases: &[MusclePhase], jac: &mut [f64]);
    /// ∂f/∂t (only the activations depend on t). `dfdt` arrives zeroed.
    fn time_derivative(&self, t: f64, y: &[f64], phases: &[MusclePhase], dfdt: &mut [f64]);
    /// `jacobian` and `time_derivative` at one (t, y) (a step's start needs both); the
    /// generated arm computes what they share once. Both arrays arrive zeroed.
    fn jacobian_and_time_derivative(
        &self,
        t: f64,
        y: &[f64],
        phases: &[MusclePhase],
        jac: &mut [f64],
        dfdt: &mut [f64],
    ) {
        self.jacobian(t, y, phases, jac);
        self.time_derivative(t, y, phases, dfdt);
    }
    /// `jacobian` and `time_derivative` write the same entries at every call (as
    /// generated code does), so their storage need be zeroed only once
    /// (`rosenbrock::System::fixed_sparsity`).
    fn fixed_sparsity(&self) -> bool {
        false
    }
    /// Integrates these equations over a schedule's pieces (`system`) from t = 0 to
    /// `end_s`, sampling at `times`, with the linear algebra that suits them: by default
    /// the dense LU sized at run time; the compiled arm solves its W through its joints'
    /// Schur complement ([`rosenbrock::linalg::MechanicalBlocks`]).
    fn integrate(
        system: &mut ArmSystem<Self>,
        solver: &rosenbrock::Rosenbrock,
        y: &mut [f64],
        end_s: f64,
        times: &[f64],
        observe: &mut dyn FnMut(f64, &[f64]),
    ) -> Result<rosenbrock::Stats, rosenbrock::IntegrationError>
    where
        Self: Sized,
    {
        solver.integrate(system, 0.0, y, end_s, times, observe)
    }
    /// Each muscle's activation, torques and CC velocity at (t, y).
    fn muscle_outputs(&self, t: f64, y: &[f64], phases: &[MusclePhase], out: &mut [MuscleOutput]);
    /// Each muscle's SEC + PEC torque (N·m, action frame), as `muscle_outputs`'s
    /// `torque_nm`: what the limit checks need at every sample.
    fn muscle_torques(&self, t: f64, y: &[f64], phases: &[MusclePhase], torque_nm: &mut [f64]) {
        let mut out = vec![MuscleOutput::default(); self.n_muscles()];
        self.muscle_outputs(t, y, phases, &mut out);
        for (m, o) in torque_nm.iter_mut().zip(&out) {
            *m = o.torque_nm;
        }
    }
    /// [`ArmDynamics::muscle_torques`] at many instants: at `times[k]` (s), state
    /// `states[k * dim..(k + 1) * dim]` and phases `phases[k]`, the torques go to
    /// `torque_nm[k * n_muscles..(k + 1) * n_muscles]`. The generated arm evaluates
    /// them in SIMD lanes, bit for bit as one at a time.
    fn muscle_torques_at(
        &self,
        times: &[f64],
        states: &[f64],
        phases: &[&[MusclePhase]],
        torque_nm: &mut [f64],
    ) {
        // One buffer for all instants (the default `muscle_torques` allocates per call).
        let (dim, nm) = (self.dim(), self.n_muscles());
        let mut out = vec![MuscleOutput::default(); nm];
        for (k, &t) in times.iter().enumerate() {
            self.muscle_outputs(t, &states[k * dim..(k + 1) * dim], phases[k], &mut out);
            for (m, o) in out.iter().enumerate() {
                torque_nm[k * nm + m] = o.torque_nm;
            }
        }
    }
}

/// One muscle at one instant. Torques are in the muscle's action frame (positive pulls
/// the joint toward the muscle's side); its torque on the joint is `sign · torque_nm`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MuscleOutput {
    /// ACT (0..1).
    pub activation: f64,
    /// SEC torque, equal to the CC torque (N·m); 0 when passive.
    pub sec_torque_nm: f64,
    /// PEC torque (N·m).
    pub pec_torque_nm: f64,
    /// SEC + PEC (N·m): what Table M3's limit applies to.
    pub torque_nm: f64,
    /// CC angular velocity (rad/s), shortening positive.
    pub cc_velocity_rad_s: f64,
}

/// An [`ArmDynamics`] driven through the pieces of one schedule.
#[derive(Debug, Clone)]
pub struct ArmSystem<D> {
    pub dynamics: D,
    /// The model's muscles, for the joints their CCs are reset to.
    muscles: Vec<Muscle>,
    pieces: Vec<Piece>,
    breakpoints: Vec<f64>,
    current: usize,
}

impl<D: ArmDynamics> ArmSystem<D> {
    /// `dynamics` are `model`'s equations; `pieces` a schedule's.
    pub fn new(model: &Model, dynamics: D, pieces: Vec<Piece>) -> Self {
        assert!(!pieces.is_empty(), "a schedule has at least one piece");
        assert_eq!(
            model.n_muscles(),
            dynamics.n_muscles(),
            "the equations are the model's"
        );
        let breakpoints = breakpoints(&pieces);
        ArmSystem {
            dynamics,
            muscles: model.muscles.clone(),
            pieces,
            breakpoints,
            current: 0,
        }
    }

    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// The muscle phases in force now.
    pub fn phases(&self) -> &[MusclePhase] {
        &self.pieces[self.current].muscles
    }

    /// The index of the piece that contains `t` (a boundary belongs to the later piece).
    pub fn piece_at(&self, t: f64) -> usize {
        piece_at(&self.pieces, t)
    }
}

/// The index of the piece of `pieces` that contains `t` (a boundary belongs to the later
/// piece; a time before the first piece gives the first).
pub fn piece_at(pieces: &[Piece], t: f64) -> usize {
    pieces.iter().rposition(|p| p.start_s <= t).unwrap_or(0)
}

/// (θ0, θ̇0, c0 = s·θ_m(0) for each muscle, θ_m its angle Σ ratio·θ_joint): zero SEC
/// stretch at t = 0.
pub fn initial_state(model: &Model) -> Vec<f64> {
    let n = model.n_segments();
    let mut y = vec![0.0; model.state_dim()];
    for (j, s) in model.segments.iter().enumerate() {
        y[j] = s.joint.initial_angle_rad;
        y[n + j] = s.joint.initial_velocity_rad_s;
    }
    for (m, muscle) in model.muscles.iter().enumerate() {
        y[2 * n + m] = muscle.action_sign() * muscle.angle(&y[..n]);
    }
    y
}

impl<D: ArmDynamics> rosenbrock::System for ArmSystem<D> {
    fn dim(&self) -> usize {
        self.dynamics.dim()
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.dynamics.rhs(t, y, self.phases(), dy)
    }

    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) {
        self.dynamics.jacobian(t, y, self.phases(), jac)
    }

    fn time_derivative(&self, t: f64, y: &[f64], _fy: &[f64], dfdt: &mut [f64]) {
        self.dynamics.time_derivative(t, y, self.phases(), dfdt)
    }

    fn jacobian_and_time_derivative(
        &self,
        t: f64,
        y: &[f64],
        _fy: &[f64],
        jac: &mut [f64],
        dfdt: &mut [f64],
    ) {
        self.dynamics
            .jacobian_and_time_derivative(t, y, self.phases(), jac, dfdt)
    }

    fn fixed_sparsity(&self) -> bool {
        self.dynamics.fixed_sparsity()
    }

    fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
    }

    fn enter_piece(&mut self, t: f64, y: &mut [f64]) {
        self.current = self.piece_at(t);
        reset_cc(&self.muscles, &self.pieces[self.current], y);
    }
}

/// A sample of a motion with its locked joints (docs/model.md, "Locked joints") at their
/// exact initial angle and zero velocity. The integration itself leaves them there bit
/// for bit (their rows and columns of the step's matrix are the identity's); a sample
/// between steps is interpolated by the dense output, `(1 − θ)·y + θ·y_new + …`, which
/// can round a constant by an ulp. `y0` is the initial state.
///
/// Over any number type: a sample carrying derivatives (dual numbers) gets constants
/// there, whose derivatives are zero.
pub fn hold_locked<R: Real>(model: &Model, y0: &[f64], y: &mut [R]) {
    let n = model.n_segments();
    for (j, s) in model.segments.iter().enumerate() {
        if s.joint.locked {
            y[j] = R::splat(y0[j]);
            y[n + j] = R::splat(0.0);
        }
    }
}

/// On entering `piece`: the CC angle of every muscle the piece resets goes back to its
/// joints (zero SEC stretch: c = s·θ_m, θ_m = Σ ratio·θ_joint). What [`ArmSystem`] and the
/// lane integrator do at a breakpoint. `muscles` are the model's.
pub fn reset_cc(muscles: &[Muscle], piece: &Piece, y: &mut [f64]) {
    reset_cc_over(muscles, &piece.reset_cc, y);
}

/// [`reset_cc`] over a number type (a state with its derivatives), for the muscles
/// flagged in `reset`: bitwise [`reset_cc`] for `f64`.
pub fn reset_cc_over<R: Real>(muscles: &[Muscle], reset: &[bool], y: &mut [R])
where
    f64: Scalar<R>,
{
    let n = (y.len() - muscles.len()) / 2;
    for (m, &reset) in reset.iter().enumerate() {
        if reset {
            let mu = &muscles[m];
            y[2 * n + m] = mu.action_sign() * mu.angle(&y[..n]);
        }
    }
}

/// One direction of a parameter of the equations: field `param` of the generated
/// `Params` (in the order of its `PARAM_NAMES`) moves by `scale` per unit along
/// `direction`. A spec number that feeds several fields (or a field in other units) is
/// one seed per field, with d field / d number as the scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSeed {
    pub param: usize,
    pub direction: usize,
    pub scale: f64,
}

/// Equations over dual numbers whose parameters carry derivatives along `P` directions
/// ([`DualDynamics::seeded`]): f, ∂f/∂y, ∂f/∂t and the muscle torques, as the methods of
/// [`DualDynamics`] of the same names, with ∂/∂parameter in the derivative parts too.
pub trait DualEquations<const P: usize>: Clone + std::fmt::Debug {
    fn rhs_dual(&self, t: f64, y: &[Dual<P>], phases: &[MusclePhase<Dual<P>>], dy: &mut [Dual<P>]);
    fn jacobian_dual(
        &self,
        t: f64,
        y: &[Dual<P>],
        phases: &[MusclePhase<Dual<P>>],
        jac: &mut [Dual<P>],
    );
    fn time_derivative_dual(
        &self,
        t: f64,
        y: &[Dual<P>],
        phases: &[MusclePhase<Dual<P>>],
        dfdt: &mut [Dual<P>],
    );
    /// `jacobian_dual` and `time_derivative_dual` at one point, in one body.
    fn jacobian_and_time_derivative_dual(
        &self,
        t: f64,
        y: &[Dual<P>],
        phases: &[MusclePhase<Dual<P>>],
        jac: &mut [Dual<P>],
        dfdt: &mut [Dual<P>],
    );
    fn muscle_torques_dual(
        &self,
        t: f64,
        y: &[Dual<P>],
        phases: &[MusclePhase<Dual<P>>],
        torque_nm: &mut [Dual<P>],
    );
}

/// Equations of motion that can also be evaluated over dual numbers carrying
/// derivatives along `P` directions (of the state, and through the muscle phases, of
/// schedule times; with [`DualDynamics::seeded`], of their own parameters): what a
/// throw's gradient needs. The generated arm provides them, with the values bitwise its
/// `f64` functions'; the hand-written reference does not.
pub trait DualDynamics: ArmDynamics + Sized {
    /// These equations with parameters over dual numbers (the generated `Arm<Dual<P>>`).
    type Seeded<const P: usize>: DualEquations<P>;
    /// The equations' parameters (the generated `Params`, in SI units), in the order of
    /// [`DualDynamics::param_names`].
    fn param_values(&self) -> Vec<f64>;
    /// The parameters these equations would have for another model of their structure,
    /// as [`DualDynamics::param_values`].
    fn param_values_of(&self, model: &Model) -> Vec<f64>;
    /// The names of the generated `Params` fields (`se_mmax_nm`).
    fn param_names(&self) -> &'static [&'static str];
    /// These equations with each parameter a dual number: its value, and along each
    /// seed's direction the seed's scale.
    fn seeded<const P: usize>(&self, seeds: &[ParamSeed]) -> Self::Seeded<P>;
    /// f over dual numbers.
    fn rhs_dual<const P: usize>(
        &self,
        t: f64,
        y: &[Dual<P>],
        phases: &[MusclePhase<Dual<P>>],
        dy: &mut [Dual<P>],
    );
    /// ∂f/∂y over dual numbers, column-major dim × dim (its derivative part is the
    /// Jacobian's directional derivative). Arrives zeroed.
    fn jacobian_dual<const P: usize>(
        &self,
        t: f64,
        y: &[Dual<P>],
        phases: &[MusclePhase<Dual<P>>],
        jac: &mut [Dual<P>],
    );
    /// ∂f/∂t over dual numbers. Arrives zeroed.
    fn time_derivative_dual<const P: usize>(
        &self,
        t: f64,
        y: &[Dual<P>],
        phases: &[MusclePhase<Dual<P>>],
        dfdt: &mut [Dual<P>],
    );
    /// `jacobian_dual` and `time_derivative_dual` at one point, in one body (as
    /// [`ArmDynamics::jacobian_and_time_derivative`]).
    fn jacobian_and_time_derivative_dual<const P: usize>(
        &self,
        t: f64,
        y: &[Dual<P>],
        phases: &[MusclePhase<Dual<P>>],
        jac: &mut [Dual<P>],
        dfdt: &mut [Dual<P>],
    );
    /// Each muscle's SEC + PEC torque (N·m, action frame) over dual numbers, as
    /// [`ArmDynamics::muscle_torques`]: what the torque limits' margins need.
    fn muscle_torques_dual<const P: usize>(
        &self,
        t: f64,
        y: &[Dual<P>],
        phases: &[MusclePhase<Dual<P>>],
        torque_nm: &mut [Dual<P>],
    );
    /// Integrates `system` with the sensitivities of its state (from t = 0 to `end_s`,
    /// sampling at `times`, the step control as `control` says), as
    /// [`ArmDynamics::integrate`] does the plain system, with the same linear algebra (so
    /// that with `SensitivityControl::ValuesOnly` the values and the steps are the plain
    /// throw's, bit for bit).
    fn integrate_dual<const P: usize>(
        control: rosenbrock::SensitivityControl<P>,
        system: &mut DualArmSystem<Self, P>,
        solver: &rosenbrock::Rosenbrock,
        y: &mut [Dual<P>],
        end_s: f64,
        times: &[f64],
        observe: &mut dyn FnMut(f64, &[Dual<P>]),
    ) -> Result<rosenbrock::Stats, rosenbrock::IntegrationError>;
}

/// An [`ArmSystem`] whose pieces carry the derivatives of their times and phases with
/// respect to `P` schedule times ([`crate::model::schedule::pieces_over`]): the system a
/// throw's gradient integrates with `rosenbrock::Rosenbrock::integrate_sensitivities`.
#[derive(Debug, Clone)]
pub struct DualArmSystem<D: DualDynamics, const P: usize> {
    /// The same system with the values of the pieces: what the step control sees.
    pub plain: ArmSystem<D>,
    pieces: Vec<Piece<Dual<P>>>,
    /// Derivatives to add to the state on entering the first piece, after its resets:
    /// (direction, ∂y/∂p per component), the jump of a breakpoint at the start.
    start_jump: Vec<(usize, Vec<f64>)>,
    /// The equations with parameters that carry derivatives, when some direction is a
    /// parameter's ([`DualArmSystem::seed_params`]); else `plain`'s, whose parameters are
    /// constants (cheaper: `f64 · Dual` rather than `Dual · Dual`).
    seeded: Option<D::Seeded<P>>,
}

impl<D: DualDynamics, const P: usize> DualArmSystem<D, P> {
    /// `dynamics` are `model`'s equations; `pieces` a schedule's, over dual numbers.
    pub fn new(model: &Model, dynamics: D, pieces: Vec<Piece<Dual<P>>>) -> Self {
        let values = pieces.iter().map(piece_values).collect();
        DualArmSystem {
            plain: ArmSystem::new(model, dynamics, values),
            pieces,
            start_jump: Vec::new(),
            seeded: None,
        }
    }

    /// Differentiates along `seeds` too: directions in which parameters of the
    /// equations move (none: the parameters stay constants).
    pub fn seed_params(&mut self, seeds: &[ParamSeed]) {
        self.seeded = (!seeds.is_empty()).then(|| self.plain.dynamics.seeded(seeds));
    }

    /// Adds `dy` to the derivatives of direction `k` on entering the first piece (after
    /// its CC resets): the jump `g_y f⁻ − f⁺` of an event at the very start moved later.
    pub fn add_start_jump(&mut self, k: usize, dy: Vec<f64>) {
        self.start_jump.push((k, dy));
    }

    fn phases(&self) -> &[MusclePhase<Dual<P>>] {
        &self.pieces[self.plain.current].muscles
    }

    /// The pieces, over dual numbers.
    pub fn dual_pieces(&self) -> &[Piece<Dual<P>>] {
        &self.pieces
    }

    /// f over dual numbers in the current piece.
    pub fn rhs_dual(&self, t: f64, y: &[Dual<P>], dy: &mut [Dual<P>]) {
        match &self.seeded {
            Some(e) => e.rhs_dual(t, y, self.phases(), dy),
            None => self.plain.dynamics.rhs_dual(t, y, self.phases(), dy),
        }
    }

    /// ∂f/∂y over dual numbers in the current piece, column-major.
    pub fn jacobian_dual(&self, t: f64, y: &[Dual<P>], jac: &mut [Dual<P>]) {
        match &self.seeded {
            Some(e) => e.jacobian_dual(t, y, self.phases(), jac),
            None => self.plain.dynamics.jacobian_dual(t, y, self.phases(), jac),
        }
    }

    /// ∂f/∂t over dual numbers in the current piece.
    pub fn time_derivative_dual(&self, t: f64, y: &[Dual<P>], dfdt: &mut [Dual<P>]) {
        match &self.seeded {
            Some(e) => e.time_derivative_dual(t, y, self.phases(), dfdt),
            None => self
                .plain
                .dynamics
                .time_derivative_dual(t, y, self.phases(), dfdt),
        }
    }

    /// ∂f/∂y and ∂f/∂t over dual numbers in the current piece, in one body.
    pub fn jacobian_and_time_derivative_dual(
        &self,
        t: f64,
        y: &[Dual<P>],
        jac: &mut [Dual<P>],
        dfdt: &mut [Dual<P>],
    ) {
        match &self.seeded {
            Some(e) => e.jacobian_and_time_derivative_dual(t, y, self.phases(), jac, dfdt),
            None => self.plain.dynamics.jacobian_and_time_derivative_dual(
                t,
                y,
                self.phases(),
                jac,
                dfdt,
            ),
        }
    }

    /// Each muscle's SEC + PEC torque (N·m) over dual numbers at `t` in the piece whose
    /// dual phases are `phases`.
    pub fn muscle_torques_dual(
        &self,
        t: f64,
        y: &[Dual<P>],
        phases: &[MusclePhase<Dual<P>>],
        torque_nm: &mut [Dual<P>],
    ) {
        match &self.seeded {
            Some(e) => e.muscle_torques_dual(t, y, phases, torque_nm),
            None => self
                .plain
                .dynamics
                .muscle_torques_dual(t, y, phases, torque_nm),
        }
    }

    /// ∂τ/∂p of breakpoint `k` (the start of piece k + 1), s per s.
    pub fn breakpoint_sensitivity(&self, k: usize) -> [f64; P] {
        self.pieces[k + 1].start_s.eps
    }

    /// On entering the piece at `t`: its phases, and the CC resets over dual numbers.
    pub fn enter_piece_dual(&mut self, t: f64, y: &mut [Dual<P>]) {
        self.plain.current = self.plain.piece_at(t);
        let reset = &self.pieces[self.plain.current].reset_cc;
        reset_cc_over(&self.plain.muscles, reset, y);
        for (k, dy) in std::mem::take(&mut self.start_jump) {
            for (d, s) in y.iter_mut().zip(dy) {
                d.eps[k] += s;
            }
        }
    }
}

/// The values of a piece over dual numbers: bitwise the piece [`crate::model::schedule::pieces`]
/// gives for the same schedule.
fn piece_values<const P: usize>(p: &Piece<Dual<P>>) -> Piece {
    Piece {
        start_s: p.start_s.re,
        end_s: p.end_s.re,
        muscles: p
            .muscles
            .iter()
            .map(|m| MusclePhase {
                active: m.active,
                base: m.base.re,
                amp: m.amp.re,
                t0_s: m.t0_s.re,
                tau_s: m.tau_s.re,
            })
            .collect(),
        reset_cc: p.reset_cc.clone(),
    }
}

impl<D: DualDynamics, const P: usize> rosenbrock::System for DualArmSystem<D, P> {
    fn dim(&self) -> usize {
        self.plain.dim()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.plain.rhs(t, y, dy)
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) {
        self.plain.jacobian(t, y, jac)
    }
    fn time_derivative(&self, t: f64, y: &[f64], fy: &[f64], dfdt: &mut [f64]) {
        self.plain.time_derivative(t, y, fy, dfdt)
    }
    fn jacobian_and_time_derivative(
        &self,
        t: f64,
        y: &[f64],
        fy: &[f64],
        jac: &mut [f64],
        dfdt: &mut [f64],
    ) {
        self.plain.jacobian_and_time_derivative(t, y, fy, jac, dfdt)
    }
    fn fixed_sparsity(&self) -> bool {
        self.plain.fixed_sparsity()
    }
    fn breakpoints(&self) -> &[f64] {
        self.plain.breakpoints()
    }
    fn enter_piece(&mut self, t: f64, y: &mut [f64]) {
        self.plain.enter_piece(t, y)
    }
}

/// The times (s) where a schedule's pieces meet: the system's breakpoints.
pub fn breakpoints(pieces: &[Piece]) -> Vec<f64> {
    pieces.iter().skip(1).map(|p| p.start_s).collect()
}
