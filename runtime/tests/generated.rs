//! The generated equations against numerics: the Jacobian against finite differences,
//! energy conservation of the chain with muscles and damping off, for the bundled arm
//! and for chains of two and four segments.

mod common;

use common::*;
use model_spec::Model;
use runtime::model::dynamics::ArmDynamics;
use runtime::model::generated::{self, fixtures};
use runtime::model::schedule::MusclePhase;

/// Richardson-extrapolated central differences of f, column by column (error O(h⁴), so
/// the comparison is limited by roundoff, not truncation). A column where f has a kink
/// (a branch of the muscle model switches between y − h and y + h) is `None`: there the
/// one-sided quotients disagree and no derivative exists to compare with.
fn fd_column(
    d: &dyn ArmDynamics,
    t: f64,
    y: &[f64],
    ph: &[MusclePhase],
    j: usize,
) -> Option<Vec<f64>> {
    let n = y.len();
    let h = 1e-5 * y[j].abs().max(1.0);
    let eval = |dy: f64| {
        let mut z = y.to_vec();
        z[j] += dy;
        let mut f = vec![0.0; n];
        d.rhs(t, &z, ph, &mut f);
        f
    };
    let (fp, f0, fm) = (eval(h), eval(0.0), eval(-h));
    let (fp2, fm2) = (eval(h / 2.0), eval(-h / 2.0));
    let mut col = vec![0.0; n];
    for i in 0..n {
        let fwd = (fp[i] - f0[i]) / h;
        let bwd = (f0[i] - fm[i]) / h;
        let scale = fwd.abs().max(bwd.abs()).max(1.0);
        if (fwd - bwd).abs() > 1e-2 * scale {
            return None;
        }
        let d1 = (fp[i] - fm[i]) / (2.0 * h);
        let d2 = (fp2[i] - fm2[i]) / h;
        col[i] = (4.0 * d2 - d1) / 3.0;
    }
    Some(col)
}

fn check_jacobian(d: &dyn ArmDynamics, m: &Model, samples: usize, seed: u64) {
    let n = d.dim();
    let mut rng = Rng(seed);
    let mut compared = 0;
    let mut worst: f64 = 0.0;
    for _ in 0..samples {
        let t = rng.range(0.0, 0.6);
        let y = random_state(m, &mut rng);
        let ph = random_phases(m, t, &mut rng);
        let mut jac = vec![0.0; n * n];
        d.jacobian(t, &y, &ph, &mut jac);
        for j in 0..n {
            let Some(col) = fd_column(d, t, &y, &ph, j) else {
                continue;
            };
            compared += 1;
            for i in 0..n {
                let got = jac[i + j * n];
                let want = col[i];
                // Relative to the column's scale: entries that cancel to ~0 are compared
                // with the rounding of their neighbours.
                let scale = col.iter().fold(1.0f64, |a, x| a.max(x.abs()));
                let err = (got - want).abs() / scale;
                worst = worst.max(err);
                assert!(
                    err < 1e-6,
                    "∂f[{i}]/∂y[{j}] at t = {t}: generated {got}, finite differences {want}\ny = {y:?}\nphases = {ph:?}"
                );
            }
        }
    }
    assert!(
        compared > samples * n * 8 / 10,
        "only {compared} of {} columns were smooth enough to compare",
        samples * n
    );
    eprintln!("worst relative Jacobian error {worst:.2e} over {compared} columns");
}

#[test]
fn arm_jacobian_matches_finite_differences() {
    let m = bundled();
    let arm = generated::arm::Arm::from_model(&m).unwrap();
    check_jacobian(&arm, &m, 400, 1);
}

#[test]
fn fixture_jacobians_match_finite_differences() {
    let m2 = fixture("two_segment");
    check_jacobian(
        &fixtures::two_segment::Arm::from_model(&m2).unwrap(),
        &m2,
        100,
        2,
    );
    let m4 = fixture("four_segment");
    check_jacobian(
        &fixtures::four_segment::Arm::from_model(&m4).unwrap(),
        &m4,
        100,
        3,
    );
}

#[test]
fn time_derivative_matches_finite_differences() {
    let m = bundled();
    let arm = generated::arm::Arm::from_model(&m).unwrap();
    let n = m.state_dim();
    let mut rng = Rng(4);
    for _ in 0..300 {
        let t = rng.range(0.01, 0.6);
        let y = random_state(&m, &mut rng);
        let ph = random_phases(&m, t, &mut rng);
        let mut dfdt = vec![0.0; n];
        ArmDynamics::time_derivative(&arm, t, &y, &ph, &mut dfdt);
        // Richardson-extrapolated central differences: the activations vary on a
        // 5 ms scale, so h must be small, and f is large, so roundoff bounds the check.
        let central = |h: f64| {
            let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
            ArmDynamics::rhs(&arm, t + h, &y, &ph, &mut fp);
            ArmDynamics::rhs(&arm, t - h, &y, &ph, &mut fm);
            let d: Vec<f64> = (0..n).map(|i| (fp[i] - fm[i]) / (2.0 * h)).collect();
            (d, fp, fm)
        };
        let h = 1e-5;
        let (d1, fp, fm) = central(h);
        let (d2, _, _) = central(h / 2.0);
        let mut f0 = vec![0.0; n];
        ArmDynamics::rhs(&arm, t, &y, &ph, &mut f0);
        for i in 0..n {
            // A branch switch within ±h shows as disagreeing one-sided quotients.
            let (fwd, bwd) = ((fp[i] - f0[i]) / h, (f0[i] - fm[i]) / h);
            if (fwd - bwd).abs() > 1e-2 * fwd.abs().max(bwd.abs()).max(1.0) {
                continue;
            }
            let want = (4.0 * d2[i] - d1[i]) / 3.0;
            let roundoff = 1e3 * f64::EPSILON * f0[i].abs().max(1.0) / h;
            assert!(
                (dfdt[i] - want).abs() < 1e-6 * want.abs().max(1.0) + roundoff,
                "∂f[{i}]/∂t at t = {t}: generated {}, finite differences {want}",
                dfdt[i]
            );
        }
    }
}

/// A step's start takes ∂f/∂y and ∂f/∂t from one generated body
/// (`jacobian_and_time_derivative`): it must give the two functions' values bit for bit,
/// for one throw, in lanes and over dual numbers (else a throw's steps would depend on
/// which path its driver takes).
#[test]
fn jacobian_and_time_derivative_together_are_the_two_bit_for_bit() {
    use lanes::{Dual, F64s};
    use runtime::model::dynamics::DualDynamics;
    use runtime::model::generated::arm::{Arm, DIM, N_MUSCLES};
    let m = bundled();
    let arm = Arm::from_model(&m).unwrap();
    let mut rng = Rng(6);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for sample in 0..50 {
        let t = rng.range(0.0, 0.6);
        let y = random_state(&m, &mut rng);
        let ph = random_phases(&m, t, &mut rng);
        let (mut jac, mut dfdt) = (vec![0.0; DIM * DIM], vec![0.0; DIM]);
        ArmDynamics::jacobian(&arm, t, &y, &ph, &mut jac);
        ArmDynamics::time_derivative(&arm, t, &y, &ph, &mut dfdt);
        let (mut jac2, mut dfdt2) = (vec![0.0; DIM * DIM], vec![0.0; DIM]);
        ArmDynamics::jacobian_and_time_derivative(&arm, t, &y, &ph, &mut jac2, &mut dfdt2);
        assert_eq!(bits(&jac), bits(&jac2), "∂f/∂y, one throw, sample {sample}");
        assert_eq!(
            bits(&dfdt),
            bits(&dfdt2),
            "∂f/∂t, one throw, sample {sample}"
        );

        // In lanes: this state in lane 3, others elsewhere, as the lane driver calls it.
        let others: Vec<Vec<f64>> = (0..8).map(|_| random_state(&m, &mut rng)).collect();
        let y_of = |l: usize| if l == 3 { &y } else { &others[l] };
        let tl = F64s::<8>::from_fn(|l| if l == 3 { t } else { t + 0.01 * l as f64 });
        let yl: [F64s<8>; DIM] = std::array::from_fn(|k| F64s::from_fn(|l| y_of(l)[k]));
        let phl: [MusclePhase<F64s<8>>; N_MUSCLES] =
            std::array::from_fn(|k| MusclePhase::from_fn(|_| &ph[k]));
        let zero = F64s::splat(0.0);
        let (mut jl, mut fl) = ([zero; DIM * DIM], [zero; DIM]);
        arm.jacobian_and_time_derivative(tl, &yl, &phl, &mut jl, &mut fl);
        let lane3 = |v: &[F64s<8>]| v.iter().map(|x| x.lane(3)).collect::<Vec<_>>();
        assert_eq!(
            bits(&jac),
            bits(&lane3(&jl)),
            "∂f/∂y in lane 3, sample {sample}"
        );
        assert_eq!(
            bits(&dfdt),
            bits(&lane3(&fl)),
            "∂f/∂t in lane 3, sample {sample}"
        );

        // Over dual numbers carrying derivatives along four state directions.
        let yd: Vec<Dual<4>> = (0..DIM)
            .map(|k| Dual::new(y[k], std::array::from_fn(|d| ((k + d) % 3) as f64 - 1.0)))
            .collect();
        let phd: Vec<MusclePhase<Dual<4>>> = (0..N_MUSCLES)
            .map(|k| MusclePhase::from_fn(|_| &ph[k]))
            .collect();
        let d0 = Dual::<4>::constant(0.0);
        let (mut jd, mut fd) = (vec![d0; DIM * DIM], vec![d0; DIM]);
        arm.jacobian_dual(t, &yd, &phd, &mut jd);
        arm.time_derivative_dual(t, &yd, &phd, &mut fd);
        let (mut jd2, mut fd2) = (vec![d0; DIM * DIM], vec![d0; DIM]);
        arm.jacobian_and_time_derivative_dual(t, &yd, &phd, &mut jd2, &mut fd2);
        let dual_bits = |v: &[Dual<4>]| {
            v.iter()
                .flat_map(|d| std::iter::once(d.re).chain(d.eps))
                .map(f64::to_bits)
                .collect::<Vec<_>>()
        };
        assert_eq!(
            dual_bits(&jd),
            dual_bits(&jd2),
            "dual ∂f/∂y, sample {sample}"
        );
        assert_eq!(
            dual_bits(&fd),
            dual_bits(&fd2),
            "dual ∂f/∂t, sample {sample}"
        );
        assert_eq!(
            bits(&jac),
            bits(&jd.iter().map(|d| d.re).collect::<Vec<_>>())
        );
    }
}

/// Total energy along a trajectory of the conservative chain, by classical RK4 with a
/// small fixed step: the drift measures the Lagrangian's consistency (an error in M,
/// the velocity terms or gravity shows as energy gained or lost).
fn energy_drift(
    d: &dyn ArmDynamics,
    energy: &dyn Fn(&[f64]) -> f64,
    y0: &[f64],
    t_end: f64,
    dt: f64,
) -> (f64, f64) {
    let n = y0.len();
    let ph = vec![MusclePhase::PASSIVE; d.n_muscles()];
    let f = |y: &[f64]| {
        let mut dy = vec![0.0; n];
        d.rhs(0.0, y, &ph, &mut dy);
        dy
    };
    let mut y = y0.to_vec();
    let e0 = energy(&y);
    let mut worst: f64 = 0.0;
    let steps = (t_end / dt).round() as usize;
    for _ in 0..steps {
        let k1 = f(&y);
        let y2: Vec<f64> = (0..n).map(|i| y[i] + 0.5 * dt * k1[i]).collect();
        let k2 = f(&y2);
        let y3: Vec<f64> = (0..n).map(|i| y[i] + 0.5 * dt * k2[i]).collect();
        let k3 = f(&y3);
        let y4: Vec<f64> = (0..n).map(|i| y[i] + dt * k3[i]).collect();
        let k4 = f(&y4);
        for i in 0..n {
            y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        worst = worst.max((energy(&y) - e0).abs());
    }
    (worst, e0)
}

macro_rules! energy_test {
    ($name:ident, $module:path, $model:expr) => {
        #[test]
        fn $name() {
            use $module as g;
            let m = without_muscles_or_damping(&$model);
            let arm = g::Arm::from_model(&m).unwrap();
            // Start swinging, away from equilibrium.
            let mut y = runtime::model::dynamics::initial_state(&m);
            let nj = m.n_segments();
            for j in 0..nj {
                y[nj + j] = 3.0 * (j as f64 + 1.0) * if j % 2 == 0 { 1.0 } else { -1.0 };
            }
            let energy = |y: &[f64]| {
                let (k, v) = arm.energy(y.try_into().unwrap());
                k + v
            };
            let (drift, e0) = energy_drift(&arm, &energy, &y, 2.0, 1e-5);
            eprintln!(
                "{}: E0 = {e0:.6} J, max |ΔE| = {drift:.3e} J over 2 s",
                stringify!($name)
            );
            assert!(
                drift < 1e-9 * e0.abs().max(1.0),
                "energy drifted by {drift} J"
            );
        }
    };
}

energy_test!(arm_conserves_energy, generated::arm, bundled());
energy_test!(
    two_segment_conserves_energy,
    fixtures::two_segment,
    fixture("two_segment")
);
energy_test!(
    four_segment_conserves_energy,
    fixtures::four_segment,
    fixture("four_segment")
);

#[test]
fn defaults_are_the_spec_numbers_and_numbers_stay_runtime_values() {
    let m = bundled();
    // The generated defaults are arm.ron's numbers (a rebuild after editing a number
    // changes them), and the same numbers read at run time.
    assert_eq!(
        generated::arm::Params::default(),
        generated::arm::Params::from_model(&m)
    );
    // A number changed at run time reaches the equations without a rebuild.
    let mut stronger = m.clone();
    let se = stronger.muscle_index("SE").unwrap();
    stronger.muscles[se].mmax_nm = 88.0;
    let p = generated::arm::Params::from_model(&stronger);
    assert_eq!(p.se_mmax_nm, 88.0);
    let (a, b) = (
        generated::arm::Arm::from_model(&m).unwrap(),
        generated::arm::Arm::from_model(&stronger).unwrap(),
    );
    let mut rng = Rng(5);
    let t = 0.3;
    let y = random_state(&m, &mut rng);
    let mut ph = random_phases(&m, t, &mut rng);
    ph[se] = MusclePhase {
        active: true,
        base: 1.0,
        amp: -1.0,
        t0_s: 0.2,
        tau_s: 0.005,
    };
    let (mut fa, mut fb) = (vec![0.0; 12], vec![0.0; 12]);
    ArmDynamics::rhs(&a, t, &y, &ph, &mut fa);
    ArmDynamics::rhs(&b, t, &y, &ph, &mut fb);
    assert_ne!(fa, fb);
}

#[test]
fn a_model_of_another_structure_is_refused_with_how_to_rebuild() {
    let e = generated::arm::Arm::from_model(&fixture("four_segment")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("structure differs"), "{msg}");
    assert!(msg.contains("THROWSIM_SPEC="), "{msg}");
}
