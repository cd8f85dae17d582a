//! Many throws at once: the compiled arm integrated `L` throws at a time in SIMD lanes.
//!
//! One throw is latency-bound: its 12-state f, the small block LU and the stage solves
//! leave most of a core's vector units idle. The generated functions instantiated over
//! `lanes::F64s<L>` (`Arm::rhs`, `jacobian`, `time_derivative`) evaluate `L` throws for
//! little more than the price of one, and [`rosenbrock::lanes`] steps each lane with its
//! own step size, breakpoints and samples, refilling a lane with the next throw as soon as
//! its throw ends. Lanes share the parameters (the generated `Arm`); each has its own
//! schedule, so a batch over activation times runs entirely in lanes, and a batch over
//! spec numbers runs one parameter set at a time ([`simulate_many`] groups them).
//!
//! A throw's numbers do not depend on the lanes it shares a run with, nor on `L`: every
//! lane operation is element-wise and the step control is per lane. They equal
//! [`crate::simulate::throw::simulate`]'s bit for bit when the scalar and lane functions compute the
//! same floating-point values (tested in tests/lanes.rs).

use lanes::{F64s, Isa, Kernel};
use model_spec::Model;
use rosenbrock::lanes::{LaneSystem, LaneTask};
use rosenbrock::{IntegrationError, Rosenbrock, Stats};

use crate::model::dynamics::{breakpoints, hold_locked, initial_state, piece_at, reset_cc};
use crate::model::generated::arm::{Arm, Params, DIM, N_JOINTS, N_MUSCLES};
use crate::model::schedule::{model_pieces, MusclePhase, Piece};
use crate::simulate::throw::{judge, sample_times, Throw, ThrowError, Trajectory};

/// Lanes per run: measured fastest on the development machine (docs/performance.md).
pub const LANES: usize = 8;

/// One throw while it occupies a lane.
struct InLane<'m> {
    /// Position in the caller's list.
    index: usize,
    model: &'m Model,
    pieces: Vec<Piece>,
    breakpoints: Vec<f64>,
    times: Vec<f64>,
    /// Samples as they arrive, `DIM` values each.
    states: Vec<f64>,
}

/// The generated f, ∂f/∂y and ∂f/∂t over lanes as [`Kernel`]s, each compiled once per
/// instruction-set level ([`Isa::run`] of the generated `…_inline` functions).
struct Rhs<'a, const L: usize> {
    arm: &'a Arm,
    t: F64s<L>,
    y: &'a [F64s<L>; DIM],
    ph: &'a [MusclePhase<F64s<L>>; N_MUSCLES],
    dy: &'a mut [F64s<L>; DIM],
}

impl<const L: usize> Kernel for Rhs<'_, L> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        self.arm.rhs_inline(self.t, self.y, self.ph, self.dy)
    }
}

struct Jacobian<'a, const L: usize> {
    arm: &'a Arm,
    t: F64s<L>,
    y: &'a [F64s<L>; DIM],
    ph: &'a [MusclePhase<F64s<L>>; N_MUSCLES],
    jac: &'a mut [F64s<L>; DIM * DIM],
}

impl<const L: usize> Kernel for Jacobian<'_, L> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        self.arm.jacobian_inline(self.t, self.y, self.ph, self.jac)
    }
}

struct TimeDerivative<'a, const L: usize> {
    arm: &'a Arm,
    t: F64s<L>,
    y: &'a [F64s<L>; DIM],
    ph: &'a [MusclePhase<F64s<L>>; N_MUSCLES],
    dfdt: &'a mut [F64s<L>; DIM],
}

impl<const L: usize> Kernel for TimeDerivative<'_, L> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        self.arm
            .time_derivative_inline(self.t, self.y, self.ph, self.dfdt)
    }
}

struct JacobianAndTimeDerivative<'a, const L: usize> {
    arm: &'a Arm,
    t: F64s<L>,
    y: &'a [F64s<L>; DIM],
    ph: &'a [MusclePhase<F64s<L>>; N_MUSCLES],
    jac: &'a mut [F64s<L>; DIM * DIM],
    dfdt: &'a mut [F64s<L>; DIM],
}

impl<const L: usize> Kernel for JacobianAndTimeDerivative<'_, L> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        self.arm
            .jacobian_and_time_derivative_inline(self.t, self.y, self.ph, self.jac, self.dfdt)
    }
}

/// The compiled arm as a [`LaneSystem`]: a queue of throws of one parameter set.
struct ArmLanes<'a, const L: usize> {
    /// The instruction-set level the model functions run at.
    isa: Isa,
    arm: &'a Arm,
    models: &'a [&'a Model],
    next: usize,
    lanes: Vec<Option<InLane<'a>>>,
    phases: [MusclePhase<F64s<L>>; N_MUSCLES],
    results: Vec<Option<Result<Throw, ThrowError>>>,
}

impl<const L: usize> ArmLanes<'_, L> {
    fn set_phases(&mut self, lane: usize, piece: usize) {
        let throw = self.lanes[lane].as_ref().expect("lane holds a throw");
        for (m, ph) in throw.pieces[piece].muscles.iter().enumerate() {
            self.phases[m].set_lane(lane, ph);
        }
    }
}

impl<const L: usize> LaneSystem<DIM, L> for ArmLanes<'_, L> {
    fn rhs(&self, t: F64s<L>, y: &[F64s<L>; DIM], dy: &mut [F64s<L>; DIM]) {
        self.isa.run(Rhs {
            arm: self.arm,
            t,
            y,
            ph: &self.phases,
            dy,
        });
    }

    fn jacobian(&self, t: F64s<L>, y: &[F64s<L>; DIM], jac: &mut [[F64s<L>; DIM]; DIM]) {
        let jac = jac
            .as_flattened_mut()
            .try_into()
            .expect("DIM × DIM entries");
        self.isa.run(Jacobian {
            arm: self.arm,
            t,
            y,
            ph: &self.phases,
            jac,
        });
    }

    fn time_derivative(&self, t: F64s<L>, y: &[F64s<L>; DIM], dfdt: &mut [F64s<L>; DIM]) {
        self.isa.run(TimeDerivative {
            arm: self.arm,
            t,
            y,
            ph: &self.phases,
            dfdt,
        });
    }

    fn jacobian_and_time_derivative(
        &self,
        t: F64s<L>,
        y: &[F64s<L>; DIM],
        jac: &mut [[F64s<L>; DIM]; DIM],
        dfdt: &mut [F64s<L>; DIM],
    ) {
        // One body below AVX-512 (benches/model.rs: 12 % less a lane call than the two
        // calls; docs/performance.md). With 512-bit vectors an earlier fused body (f too)
        // spilled and was slower than separate calls; this one is unmeasured there, so
        // AVX-512 keeps the two calls until it is.
        if self.isa == Isa::Avx512 {
            self.jacobian(t, y, jac);
            self.time_derivative(t, y, dfdt);
            return;
        }
        let jac = jac
            .as_flattened_mut()
            .try_into()
            .expect("DIM × DIM entries");
        self.isa.run(JacobianAndTimeDerivative {
            arm: self.arm,
            t,
            y,
            ph: &self.phases,
            jac,
            dfdt,
        });
    }

    fn fixed_sparsity(&self) -> bool {
        true
    }

    fn breakpoints(&self, lane: usize) -> &[f64] {
        self.lanes[lane]
            .as_ref()
            .map_or(&[], |th| th.breakpoints.as_slice())
    }

    fn enter_piece(&mut self, lane: usize, t: f64, y: &mut [f64; DIM]) {
        let Some(throw) = self.lanes[lane].as_ref() else {
            return;
        };
        let k = piece_at(&throw.pieces, t);
        reset_cc(&throw.model.muscles, &throw.pieces[k], y);
        self.set_phases(lane, k);
    }

    fn load(&mut self, lane: usize) -> Option<LaneTask<DIM>> {
        if self.next >= self.models.len() {
            self.lanes[lane] = None;
            return None;
        }
        let index = self.next;
        self.next += 1;
        let model = self.models[index];
        let pieces = model_pieces(model, &model.schedule);
        let times = sample_times(model, 1);
        let y0: [f64; DIM] = initial_state(model)
            .try_into()
            .expect("the model has the compiled structure");
        self.lanes[lane] = Some(InLane {
            index,
            model,
            breakpoints: breakpoints(&pieces),
            states: Vec::with_capacity(times.len() * DIM),
            times,
            pieces,
        });
        self.set_phases(lane, 0);
        Some(LaneTask {
            t0: 0.0,
            t_end: model.end_time_s,
            y0,
        })
    }

    fn sample_times(&self, lane: usize) -> &[f64] {
        self.lanes[lane]
            .as_ref()
            .map_or(&[], |th| th.times.as_slice())
    }

    fn observe(&mut self, lane: usize, _t: f64, y: &[f64; DIM]) {
        if let Some(th) = self.lanes[lane].as_mut() {
            th.states.extend_from_slice(y);
            if th.model.segments.iter().any(|s| s.joint.locked) {
                let at = th.states.len() - DIM;
                hold_locked(th.model, &initial_state(th.model), &mut th.states[at..]);
            }
        }
    }

    fn finish(&mut self, lane: usize, _y: &[f64; DIM], result: Result<Stats, IntegrationError>) {
        let Some(th) = self.lanes[lane].take() else {
            return;
        };
        let outcome = result.map_err(ThrowError::from).and_then(|stats| {
            let traj = Trajectory {
                dim: DIM,
                times_s: th.times,
                states: th.states,
                pieces: Vec::new(),
            };
            let mut throw = judge(th.model, self.arm, &th.pieces, &traj, 1)?;
            throw.work = stats.into();
            Ok(throw)
        });
        self.results[th.index] = Some(outcome);
    }
}

/// The throws of `models`, which must all have the parameters of `arm` (the compiled
/// structure and equal [`Params`]), `L` at a time. Results are in the order of `models`.
pub fn simulate_lanes<const L: usize>(
    arm: &Arm,
    models: &[&Model],
    solver: &Rosenbrock,
) -> Vec<Result<Throw, ThrowError>> {
    simulate_lanes_at::<L>(Isa::current(), arm, models, solver)
}

/// [`simulate_lanes`] with the lane arithmetic compiled for `isa` (one the CPU has,
/// [`Isa::supported`]): the same numbers at every level, only the speed differs.
///
/// # Panics
///
/// If the CPU lacks `isa`.
pub fn simulate_lanes_at<const L: usize>(
    isa: Isa,
    arm: &Arm,
    models: &[&Model],
    solver: &Rosenbrock,
) -> Vec<Result<Throw, ThrowError>> {
    let mut system = ArmLanes::<L> {
        isa,
        arm,
        models,
        next: 0,
        lanes: (0..L).map(|_| None).collect(),
        phases: [MusclePhase::default(); N_MUSCLES],
        results: vec![None; models.len()],
    };
    solver.integrate_lanes_at::<DIM, N_JOINTS, L, _>(isa, &mut system);
    system
        .results
        .into_iter()
        .map(|r| r.unwrap_or(Err(ThrowError::Unfinished)))
        .collect()
}

/// Summaries of the throws of `models` (as [`crate::simulate::throw::simulate`] with
/// `Detail::Summary` gives them, in order), [`LANES`] at a time: consecutive models with
/// equal parameters share a run. A model of another structure than the compiled one
/// gets that error.
pub fn simulate_many(models: &[&Model], solver: &Rosenbrock) -> Vec<Result<Throw, ThrowError>> {
    let mut out = Vec::with_capacity(models.len());
    let mut start = 0;
    while start < models.len() {
        let arm = match Arm::from_model(models[start]) {
            Ok(arm) => arm,
            Err(e) => {
                out.push(Err(e.into()));
                start += 1;
                continue;
            }
        };
        let mut end = start + 1;
        while end < models.len() && same_params(arm.params(), models[end]) {
            end += 1;
        }
        out.extend(simulate_lanes::<LANES>(&arm, &models[start..end], solver));
        start = end;
    }
    out
}

fn same_params(p: &Params, model: &Model) -> bool {
    model.structure().fingerprint() == crate::model::generated::arm::STRUCTURE
        && Params::from_model(model) == *p
}
