//! The equations of motion generated at build time (see runtime/build.rs), and the glue
//! that makes each generated model an [`ArmDynamics`].

use crate::model::dynamics::{ArmDynamics, StructureMismatch};
use crate::model::schedule::MusclePhase;

macro_rules! generated_model {
    ($(#[$doc:meta])* $name:ident, $file:literal) => {
        $(#[$doc])*
        pub mod $name {
            #![allow(clippy::all, clippy::pedantic)]
            include!(concat!(env!("OUT_DIR"), "/", $file));

            impl Arm {
                /// The compiled equations with a run-time model's numbers, if the
                /// model has the structure they were generated from.
                pub fn from_model(
                    m: &model_spec::Model,
                ) -> Result<Self, super::StructureMismatch> {
                    let given = m.structure().fingerprint();
                    if given != STRUCTURE {
                        return Err(super::StructureMismatch {
                            compiled: STRUCTURE.to_string(),
                            given,
                        });
                    }
                    Ok(Arm::new(Params::from_model(m)))
                }
            }

            /// Slices of the caller as the generated functions' arrays.
            fn sized<'a, T, const N: usize>(v: &'a [T]) -> &'a [T; N] {
                v.try_into().expect("a slice of the compiled arm's size")
            }

            fn sized_mut<'a, T, const N: usize>(v: &'a mut [T]) -> &'a mut [T; N] {
                v.try_into().expect("a slice of the compiled arm's size")
            }

            // f, ∂f/∂y and ∂f/∂t over dual numbers as kernels compiled at the running
            // CPU's instruction-set level (`lanes::Isa::run` of the `…_inline`
            // functions), as the lanes' are: the derivative parts are loops of P.
            macro_rules! dual_kernel {
                ($kernel:ident, $inline:ident, $len:expr) => {
                    struct $kernel<'a, S, const P: usize> {
                        arm: &'a Arm<S>,
                        t: lanes::Dual<P>,
                        y: &'a [lanes::Dual<P>; DIM],
                        ph: &'a Phases<lanes::Dual<P>>,
                        out: &'a mut [lanes::Dual<P>; $len],
                    }
                    impl<S, const P: usize> lanes::Kernel for $kernel<'_, S, P>
                    where
                        S: lanes::Real<Bool = bool> + lanes::Scalar<lanes::Dual<P>>,
                        f64: lanes::Scalar<S>,
                        lanes::Dual<P>: lanes::Over<S>,
                    {
                        type Output = ();
                        #[inline(always)]
                        fn run(self) {
                            self.arm.$inline::<lanes::Dual<P>>(self.t, self.y, self.ph, self.out)
                        }
                    }
                };
            }
            // The same for one throw (`f64`): the scalar arithmetic is unchanged by the
            // level (IEEE operations, no fusing), only its encoding and, where the body
            // has independent work, its vector use.
            macro_rules! scalar_kernel {
                ($kernel:ident, $inline:ident, $len:expr) => {
                    struct $kernel<'a> {
                        arm: &'a Arm,
                        t: f64,
                        y: &'a [f64; DIM],
                        ph: &'a Phases<f64>,
                        out: &'a mut [f64; $len],
                    }
                    impl lanes::Kernel for $kernel<'_> {
                        type Output = ();
                        #[inline(always)]
                        fn run(self) {
                            self.arm.$inline::<f64>(self.t, self.y, self.ph, self.out)
                        }
                    }
                };
            }
            scalar_kernel!(ScalarRhs, rhs_one_throw_inline, DIM);
            scalar_kernel!(ScalarJacobian, jacobian_inline, DIM * DIM);
            scalar_kernel!(ScalarTimeDerivative, time_derivative_inline, DIM);
            scalar_kernel!(ScalarMuscleTorques, muscle_torques_inline, N_MUSCLES);
            /// ∂f/∂y and ∂f/∂t of one throw in one body (`jacobian_and_time_derivative`).
            struct ScalarJacobianAndTimeDerivative<'a> {
                arm: &'a Arm,
                t: f64,
                y: &'a [f64; DIM],
                ph: &'a Phases<f64>,
                jac: &'a mut [f64; DIM * DIM],
                dfdt: &'a mut [f64; DIM],
            }
            impl lanes::Kernel for ScalarJacobianAndTimeDerivative<'_> {
                type Output = ();
                #[inline(always)]
                fn run(self) {
                    self.arm.jacobian_and_time_derivative_inline::<f64>(
                        self.t, self.y, self.ph, self.jac, self.dfdt,
                    )
                }
            }

            /// The torques at many instants, `LANES` instants at a time in lanes, as
            /// one kernel (the limit checks read them at every sample of a throw).
            struct TorquesAt<'a> {
                arm: &'a Arm,
                times: &'a [f64],
                states: &'a [f64],
                phases: &'a [&'a [super::MusclePhase]],
                torque_nm: &'a mut [f64],
            }
            impl lanes::Kernel for TorquesAt<'_> {
                type Output = ();
                #[inline(always)]
                fn run(self) {
                    use lanes::F64s;
                    const L: usize = crate::model::dynamics::LANES;
                    let Self { arm, times, states, phases, torque_nm } = self;
                    for (c, chunk) in times.chunks(L).enumerate() {
                        // A short last chunk repeats its last instant in the spare lanes.
                        let k0 = c * L;
                        let at = |l: usize| k0 + l.min(chunk.len() - 1);
                        let t = F64s::<L>::from_fn(|l| times[at(l)]);
                        let y: [F64s<L>; DIM] =
                            std::array::from_fn(|i| F64s::from_fn(|l| states[at(l) * DIM + i]));
                        let ph: [super::MusclePhase<F64s<L>>; N_MUSCLES] = std::array::from_fn(|m| {
                            super::MusclePhase::from_fn(|l| &phases[at(l)][m])
                        });
                        let mut out = [F64s::splat(0.0); N_MUSCLES];
                        arm.muscle_torques_inline(t, &y, &ph, &mut out);
                        for l in 0..chunk.len() {
                            for m in 0..N_MUSCLES {
                                torque_nm[(k0 + l) * N_MUSCLES + m] = out[m].lane(l);
                            }
                        }
                    }
                }
            }

            dual_kernel!(DualRhs, rhs_inline, DIM);
            dual_kernel!(DualJacobian, jacobian_inline, DIM * DIM);
            dual_kernel!(DualTimeDerivative, time_derivative_inline, DIM);
            /// ∂f/∂y and ∂f/∂t over dual numbers in one body.
            struct DualJacobianAndTimeDerivative<'a, S, const P: usize> {
                arm: &'a Arm<S>,
                t: lanes::Dual<P>,
                y: &'a [lanes::Dual<P>; DIM],
                ph: &'a Phases<lanes::Dual<P>>,
                jac: &'a mut [lanes::Dual<P>; DIM * DIM],
                dfdt: &'a mut [lanes::Dual<P>; DIM],
            }
            impl<S, const P: usize> lanes::Kernel for DualJacobianAndTimeDerivative<'_, S, P>
            where
                S: lanes::Real<Bool = bool> + lanes::Scalar<lanes::Dual<P>>,
                f64: lanes::Scalar<S>,
                lanes::Dual<P>: lanes::Over<S>,
            {
                type Output = ();
                #[inline(always)]
                fn run(self) {
                    self.arm.jacobian_and_time_derivative_inline::<lanes::Dual<P>>(
                        self.t, self.y, self.ph, self.jac, self.dfdt,
                    )
                }
            }

            // One body for both: parameters as `f64` (times only) or as dual numbers
            // (`--wrt`, the `Seeded` equations).
            impl<S, const P: usize> crate::model::dynamics::DualEquations<P> for Arm<S>
            where
                S: lanes::Real<Bool = bool> + lanes::Scalar<lanes::Dual<P>>,
                f64: lanes::Scalar<S>,
                lanes::Dual<P>: lanes::Over<S>,
            {
                fn rhs_dual(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>],
                    ph: &[crate::model::schedule::MusclePhase<lanes::Dual<P>>],
                    dy: &mut [lanes::Dual<P>],
                ) {
                    lanes::Isa::current().run(DualRhs {
                        arm: self,
                        t: lanes::Dual::constant(t),
                        y: sized(y),
                        ph: sized(ph),
                        out: sized_mut(dy),
                    })
                }
                fn jacobian_dual(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>],
                    ph: &[crate::model::schedule::MusclePhase<lanes::Dual<P>>],
                    jac: &mut [lanes::Dual<P>],
                ) {
                    lanes::Isa::current().run(DualJacobian {
                        arm: self,
                        t: lanes::Dual::constant(t),
                        y: sized(y),
                        ph: sized(ph),
                        out: sized_mut(jac),
                    })
                }
                fn time_derivative_dual(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>],
                    ph: &[crate::model::schedule::MusclePhase<lanes::Dual<P>>],
                    dfdt: &mut [lanes::Dual<P>],
                ) {
                    lanes::Isa::current().run(DualTimeDerivative {
                        arm: self,
                        t: lanes::Dual::constant(t),
                        y: sized(y),
                        ph: sized(ph),
                        out: sized_mut(dfdt),
                    })
                }
                fn jacobian_and_time_derivative_dual(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>],
                    ph: &[crate::model::schedule::MusclePhase<lanes::Dual<P>>],
                    jac: &mut [lanes::Dual<P>],
                    dfdt: &mut [lanes::Dual<P>],
                ) {
                    lanes::Isa::current().run(DualJacobianAndTimeDerivative {
                        arm: self,
                        t: lanes::Dual::constant(t),
                        y: sized(y),
                        ph: sized(ph),
                        jac: sized_mut(jac),
                        dfdt: sized_mut(dfdt),
                    })
                }
                fn muscle_torques_dual(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>],
                    ph: &[crate::model::schedule::MusclePhase<lanes::Dual<P>>],
                    torque_nm: &mut [lanes::Dual<P>],
                ) {
                    self.muscle_torques::<lanes::Dual<P>>(lanes::Dual::constant(t), sized(y), sized(ph), sized_mut(torque_nm))
                }
            }

            impl crate::model::dynamics::DualDynamics for Arm {
                type Seeded<const P: usize> = Arm<lanes::Dual<P>>;
                fn param_values(&self) -> Vec<f64> {
                    self.params().values().to_vec()
                }
                fn param_values_of(&self, m: &model_spec::Model) -> Vec<f64> {
                    Params::from_model(m).values().to_vec()
                }
                fn param_names(&self) -> &'static [&'static str] {
                    &PARAM_NAMES
                }
                fn seeded<const P: usize>(
                    &self,
                    seeds: &[crate::model::dynamics::ParamSeed],
                ) -> Arm<lanes::Dual<P>> {
                    Arm::new(self.params().map(|k, x| {
                        let mut d = lanes::Dual::constant(x);
                        for s in seeds.iter().filter(|s| s.param == k) {
                            d.eps[s.direction] += s.scale;
                        }
                        d
                    }))
                }
                fn rhs_dual<const P: usize>(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>],
                    ph: &[crate::model::schedule::MusclePhase<lanes::Dual<P>>],
                    dy: &mut [lanes::Dual<P>],
                ) {
                    crate::model::dynamics::DualEquations::<P>::rhs_dual(self, t, y, ph, dy)
                }
                fn jacobian_dual<const P: usize>(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>],
                    ph: &[crate::model::schedule::MusclePhase<lanes::Dual<P>>],
                    jac: &mut [lanes::Dual<P>],
                ) {
                    crate::model::dynamics::DualEquations::<P>::jacobian_dual(self, t, y, ph, jac)
                }
                fn time_derivative_dual<const P: usize>(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>],
                    ph: &[crate::model::schedule::MusclePhase<lanes::Dual<P>>],
                    dfdt: &mut [lanes::Dual<P>],
                ) {
                    crate::model::dynamics::DualEquations::<P>::time_derivative_dual(self, t, y, ph, dfdt)
                }
                fn jacobian_and_time_derivative_dual<const P: usize>(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>],
                    ph: &[crate::model::schedule::MusclePhase<lanes::Dual<P>>],
                    jac: &mut [lanes::Dual<P>],
                    dfdt: &mut [lanes::Dual<P>],
                ) {
                    crate::model::dynamics::DualEquations::<P>::jacobian_and_time_derivative_dual(
                        self, t, y, ph, jac, dfdt,
                    )
                }
                fn muscle_torques_dual<const P: usize>(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>],
                    ph: &[crate::model::schedule::MusclePhase<lanes::Dual<P>>],
                    torque_nm: &mut [lanes::Dual<P>],
                ) {
                    crate::model::dynamics::DualEquations::<P>::muscle_torques_dual(self, t, y, ph, torque_nm)
                }
                fn integrate_dual<const P: usize>(
                    control: rosenbrock::SensitivityControl<P>,
                    system: &mut crate::model::dynamics::DualArmSystem<Self, P>,
                    solver: &rosenbrock::Rosenbrock,
                    y: &mut [lanes::Dual<P>],
                    end_s: f64,
                    times: &[f64],
                    observe: &mut dyn FnMut(f64, &[lanes::Dual<P>]),
                ) -> Result<rosenbrock::Stats, rosenbrock::IntegrationError> {
                    // The plain throw's linear algebra (ArmDynamics::integrate), so that the
                    // values and the steps are bitwise its own.
                    solver.integrate_sensitivities::<
                        rosenbrock::linalg::MechanicalBlocks<DIM, N_JOINTS>, _, _, DIM, P,
                    >(control, system, 0.0, sized_mut(y), end_s, times, |t, y| observe(t, y))
                }
            }

            impl<const P: usize> rosenbrock::Sensitivities<DIM, P>
                for crate::model::dynamics::DualArmSystem<Arm, P>
            {
                fn rhs_dual(&self, t: f64, y: &[lanes::Dual<P>; DIM], dy: &mut [lanes::Dual<P>; DIM]) {
                    crate::model::dynamics::DualArmSystem::rhs_dual(self, t, y, dy)
                }
                fn jacobian_dual(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>; DIM],
                    jac: &mut [[lanes::Dual<P>; DIM]; DIM],
                ) {
                    crate::model::dynamics::DualArmSystem::jacobian_dual(self, t, y, jac.as_flattened_mut())
                }
                fn time_derivative_dual(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>; DIM],
                    dfdt: &mut [lanes::Dual<P>; DIM],
                ) {
                    crate::model::dynamics::DualArmSystem::time_derivative_dual(self, t, y, dfdt)
                }
                fn jacobian_and_time_derivative_dual(
                    &self,
                    t: f64,
                    y: &[lanes::Dual<P>; DIM],
                    jac: &mut [[lanes::Dual<P>; DIM]; DIM],
                    dfdt: &mut [lanes::Dual<P>; DIM],
                ) {
                    crate::model::dynamics::DualArmSystem::jacobian_and_time_derivative_dual(
                        self, t, y, jac.as_flattened_mut(), dfdt,
                    )
                }
                fn breakpoint_sensitivity(&self, k: usize) -> [f64; P] {
                    crate::model::dynamics::DualArmSystem::breakpoint_sensitivity(self, k)
                }
                fn enter_piece_dual(&mut self, t: f64, y: &mut [lanes::Dual<P>; DIM]) {
                    crate::model::dynamics::DualArmSystem::enter_piece_dual(self, t, y)
                }
            }

            impl super::ArmDynamics for Arm {
                fn n_joints(&self) -> usize {
                    N_JOINTS
                }
                fn n_muscles(&self) -> usize {
                    N_MUSCLES
                }
                fn muscle_joint(&self, m: usize) -> usize {
                    MUSCLE_JOINT[m]
                }
                fn muscle_sign(&self, m: usize) -> f64 {
                    MUSCLE_SIGN[m]
                }
                fn rhs(&self, t: f64, y: &[f64], ph: &[super::MusclePhase], dy: &mut [f64]) {
                    lanes::Isa::current().run(ScalarRhs { arm: self, t, y: sized(y), ph: sized(ph), out: sized_mut(dy) })
                }
                fn jacobian(&self, t: f64, y: &[f64], ph: &[super::MusclePhase], jac: &mut [f64]) {
                    lanes::Isa::current().run(ScalarJacobian { arm: self, t, y: sized(y), ph: sized(ph), out: sized_mut(jac) })
                }
                fn time_derivative(&self, t: f64, y: &[f64], ph: &[super::MusclePhase], dfdt: &mut [f64]) {
                    lanes::Isa::current().run(ScalarTimeDerivative { arm: self, t, y: sized(y), ph: sized(ph), out: sized_mut(dfdt) })
                }
                fn jacobian_and_time_derivative(
                    &self,
                    t: f64,
                    y: &[f64],
                    ph: &[super::MusclePhase],
                    jac: &mut [f64],
                    dfdt: &mut [f64],
                ) {
                    lanes::Isa::current().run(ScalarJacobianAndTimeDerivative {
                        arm: self, t, y: sized(y), ph: sized(ph), jac: sized_mut(jac), dfdt: sized_mut(dfdt),
                    })
                }
                fn fixed_sparsity(&self) -> bool {
                    // The generated functions write their structural non-zeros only.
                    true
                }
                fn integrate(
                    system: &mut crate::model::dynamics::ArmSystem<Self>,
                    solver: &rosenbrock::Rosenbrock,
                    y: &mut [f64],
                    end_s: f64,
                    times: &[f64],
                    observe: &mut dyn FnMut(f64, &[f64]),
                ) -> Result<rosenbrock::Stats, rosenbrock::IntegrationError> {
                    // W solved through the joints' Schur complement (q' = v exactly, one
                    // CC state per muscle with a diagonal block).
                    solver.integrate_with::<rosenbrock::linalg::MechanicalBlocks<DIM, N_JOINTS>, _, _>(
                        system, 0.0, y, end_s, times, observe,
                    )
                }
                fn muscle_torques(&self, t: f64, y: &[f64], ph: &[super::MusclePhase], torque_nm: &mut [f64]) {
                    lanes::Isa::current().run(ScalarMuscleTorques { arm: self, t, y: sized(y), ph: sized(ph), out: sized_mut(torque_nm) })
                }
                fn muscle_torques_at(
                    &self,
                    times: &[f64],
                    states: &[f64],
                    phases: &[&[super::MusclePhase]],
                    torque_nm: &mut [f64],
                ) {
                    lanes::Isa::current().run(TorquesAt { arm: self, times, states, phases, torque_nm })
                }
                fn muscle_outputs(
                    &self,
                    t: f64,
                    y: &[f64],
                    ph: &[super::MusclePhase],
                    out: &mut [crate::model::dynamics::MuscleOutput],
                ) {
                    let o = Arm::outputs(self, t, sized(y), sized(ph));
                    for (k, m) in out.iter_mut().enumerate() {
                        *m = crate::model::dynamics::MuscleOutput {
                            activation: o.activation[k],
                            sec_torque_nm: o.sec_torque_nm[k],
                            pec_torque_nm: o.pec_torque_nm[k],
                            torque_nm: o.muscle_torque_nm[k],
                            cc_velocity_rad_s: o.cc_velocity_rad_s[k],
                        };
                    }
                }
            }
        }
    };
}

// For the other generated models of the crate (the test rig of study::rig).
pub(crate) use generated_model;

generated_model!(
    /// The arm of the spec this crate was built with (`model-spec/arm.ron` or
    /// `THROWSIM_SPEC`).
    arm,
    "arm.rs"
);

/// Models generated from tests/fixtures, to test the generator beyond three segments,
/// on muscles crossing several joints and on locked joints (feature `fixtures`, on for the
/// tests).
#[cfg(feature = "fixtures")]
pub mod fixtures {
    use super::{ArmDynamics, MusclePhase, StructureMismatch};
    generated_model!(
        /// tests/fixtures/two_segment.ron
        two_segment,
        "two_segment.rs"
    );
    generated_model!(
        /// tests/fixtures/four_segment.ron
        four_segment,
        "four_segment.rs"
    );
    generated_model!(
        /// tests/fixtures/two_segment_biarticular.ron
        two_segment_biarticular,
        "two_segment_biarticular.rs"
    );
    generated_model!(
        /// tests/fixtures/four_segment_biarticular.ron
        four_segment_biarticular,
        "four_segment_biarticular.rs"
    );
    generated_model!(
        /// tests/fixtures/isometric_elbow.ron
        isometric_elbow,
        "isometric_elbow.rs"
    );
}

/// Models generated from the example specs of model-spec/examples (feature `fixtures`).
#[cfg(feature = "fixtures")]
pub mod examples {
    use super::{ArmDynamics, MusclePhase, StructureMismatch};
    generated_model!(
        /// model-spec/examples/biarticular.ron: the thesis arm with bi-articular muscles.
        biarticular,
        "example_biarticular.rs"
    );
    generated_model!(
        /// model-spec/examples/trunk.ron: the thesis arm on a trunk.
        trunk,
        "example_trunk.rs"
    );
}

/// The generated source of the compiled arm, as `throwsim codegen` prints it.
pub const ARM_SOURCE: &str = include_str!(concat!(env!("OUT_DIR"), "/arm.rs"));
