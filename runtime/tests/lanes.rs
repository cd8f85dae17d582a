//! Throws integrated in SIMD lanes (`runtime::simulate::lanes`) against the same throws one at
//! a time (`runtime::simulate::throw::simulate`): every number equal, bit for bit, whatever the
//! lanes share a run with.

mod common;

use lanes::F64s;
use model_spec::Model;
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::model::dynamics::ArmDynamics;
use runtime::model::generated::arm::{Arm, DIM, N_MUSCLES};
use runtime::model::schedule::MusclePhase;
use runtime::simulate::lanes::{simulate_lanes, simulate_lanes_at, simulate_many};
use runtime::simulate::throw::{simulate, Detail, Throw, ThrowError};

use common::{bundled, random_phases, random_state, Rng};

/// The bundled schedule with every activation time moved by up to ±20 ms.
fn jittered(n: usize, seed: u64) -> Vec<Model> {
    let base = bundled();
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| {
            let mut m = base.clone();
            for acts in &mut m.schedule {
                for act in acts.iter_mut() {
                    act.on_s = (act.on_s + rng.range(-0.02, 0.02)).clamp(0.0, 0.5);
                    if let Some(off) = act.off_s.as_mut() {
                        *off = (*off + rng.range(-0.02, 0.02)).max(act.on_s + 1e-3);
                    }
                }
            }
            m
        })
        .collect()
}

fn scalar(m: &Model, s: &Rosenbrock) -> Result<Throw, ThrowError> {
    simulate(
        m,
        Arm::from_model(m).unwrap(),
        &m.schedule,
        s,
        Detail::Summary,
    )
}

fn solver(method: Method, rtol: f64) -> Rosenbrock {
    Rosenbrock::new(method, Options::with_rtol(rtol))
}

/// Equal in every field, floats by their bits; prints the first difference.
fn assert_same(i: usize, lane: &Result<Throw, ThrowError>, one: &Result<Throw, ThrowError>) {
    match (lane, one) {
        (Ok(a), Ok(b)) => {
            assert_eq!(
                a.range_m.to_bits(),
                b.range_m.to_bits(),
                "throw {i}: range {} in lanes, {} alone",
                a.range_m,
                b.range_m
            );
            assert_eq!(a, b, "throw {i}");
        }
        (Err(a), Err(b)) => assert_eq!(a, b, "throw {i}"),
        _ => panic!("throw {i}: {lane:?} in lanes, {one:?} alone"),
    }
}

#[test]
fn lanes_give_the_scalar_throws_bit_for_bit() {
    let models = jittered(40, 7);
    let refs: Vec<&Model> = models.iter().collect();
    for (method, rtol) in [(Method::Rodas5P, 1e-4), (Method::Rodas4, 1e-3)] {
        let s = solver(method, rtol);
        let lanes = simulate_many(&refs, &s);
        assert_eq!(lanes.len(), models.len());
        for (i, m) in models.iter().enumerate() {
            assert_same(i, &lanes[i], &scalar(m, &s));
        }
    }
}

#[test]
fn every_instruction_set_level_gives_the_scalar_throws_bit_for_bit() {
    // The lane kernels compiled for each level this CPU has (the dispatch of
    // `lanes::Isa::run`): the numbers may not depend on the vector width or on FMA
    // being available. On this project's development and CI machine that is all three.
    let models = jittered(24, 11);
    let refs: Vec<&Model> = models.iter().collect();
    let arm = Arm::from_model(&models[0]).unwrap();
    let s = solver(Method::Rodas5P, 1e-4);
    let one: Vec<_> = models.iter().map(|m| scalar(m, &s)).collect();
    let levels = lanes::Isa::supported();
    eprintln!("levels compared: {levels:?}");
    for isa in levels {
        let got = simulate_lanes_at::<8>(isa, &arm, &refs, &s);
        for i in 0..models.len() {
            assert_same(i, &got[i], &one[i]);
        }
    }
}

#[test]
fn a_throw_does_not_depend_on_its_lane_mates_or_the_lane_count() {
    let models = jittered(13, 11);
    let s = solver(Method::Rodas5P, 1e-4);
    let arm = Arm::from_model(&models[0]).unwrap();
    let forward: Vec<&Model> = models.iter().collect();
    let backward: Vec<&Model> = models.iter().rev().collect();
    let a = simulate_lanes::<8>(&arm, &forward, &s);
    let b = simulate_lanes::<4>(&arm, &backward, &s);
    let c = simulate_lanes::<1>(&arm, &forward, &s);
    for i in 0..models.len() {
        assert_same(i, &a[i], &b[models.len() - 1 - i]);
        assert_same(i, &a[i], &c[i]);
    }
}

#[test]
fn parameter_sets_are_grouped_and_failures_stay_in_their_lane() {
    // Three parameter sets, interleaved, and one throw that cannot finish in the steps
    // it is allowed: each result must still equal its scalar twin.
    let mut models = jittered(12, 3);
    for (i, m) in models.iter_mut().enumerate() {
        m.muscles[0].mmax_nm *= 1.0 + 0.05 * (i / 4) as f64;
    }
    models[5].end_time_s = 0.45;
    let refs: Vec<&Model> = models.iter().collect();
    let mut s = solver(Method::Rodas5P, 1e-4);
    let lanes = simulate_many(&refs, &s);
    for (i, m) in models.iter().enumerate() {
        assert_same(i, &lanes[i], &scalar(m, &s));
    }
    // Too few steps for any throw: every lane fails exactly as the scalar solve does.
    s = Rosenbrock::new(
        Method::Rodas5P,
        Options {
            max_steps: 30,
            ..Options::tolerances(1e-4, 1e-6)
        },
    );
    let lanes = simulate_many(&refs, &s);
    for (i, m) in models.iter().enumerate() {
        let one = scalar(m, &s);
        assert!(one.is_err(), "throw {i} finished in 30 steps");
        assert_same(i, &lanes[i], &one);
    }
}

#[test]
fn a_model_of_another_structure_is_refused_per_throw() {
    let models = jittered(3, 5);
    let other = common::fixture("two_segment");
    let refs: Vec<&Model> = vec![&models[0], &other, &models[1], &models[2]];
    let s = solver(Method::Rodas5P, 1e-3);
    let out = simulate_many(&refs, &s);
    assert_eq!(out.len(), 4);
    let err = out[1].as_ref().unwrap_err();
    assert!(
        matches!(err, runtime::simulate::throw::ThrowError::Structure(_)),
        "{err}"
    );
    for (k, i) in [(0, 0), (2, 1), (3, 2)] {
        assert_same(k, &out[k], &scalar(&models[i], &s));
    }
}

/// Eight random (t, y, phases), one per lane, as the generated functions take them
/// instantiated over 8 lanes.
struct Inputs {
    t: F64s<8>,
    y: [F64s<8>; DIM],
    ph: Vec<Vec<MusclePhase>>,
    ph_lanes: [MusclePhase<F64s<8>>; N_MUSCLES],
}

fn inputs(m: &Model, rng: &mut Rng) -> Inputs {
    let mut t = F64s::splat(0.0);
    let mut y = [F64s::splat(0.0); DIM];
    let mut ph = Vec::new();
    let mut ph_lanes = [MusclePhase::<F64s<8>>::default(); N_MUSCLES];
    for l in 0..8 {
        t[l] = rng.range(0.0, 0.6);
        let yl = random_state(m, rng);
        for k in 0..DIM {
            y[k][l] = yl[k];
        }
        let p = random_phases(m, t[l], rng);
        for (k, pk) in p.iter().enumerate() {
            ph_lanes[k].set_lane(l, pk);
        }
        ph.push(p);
    }
    Inputs { t, y, ph, ph_lanes }
}

#[test]
fn generated_functions_in_lanes_equal_them_one_throw_at_a_time_bit_for_bit() {
    // Random states (both force-velocity branches, large stretches) and phases (passive,
    // rising, decaying) differing per lane, so every select takes both ways somewhere.
    let m = bundled();
    let arm = Arm::from_model(&m).unwrap();
    let mut rng = Rng(21);
    let bits = |x: f64| x.to_bits();
    for _ in 0..200 {
        let x = inputs(&m, &mut rng);
        let zero = F64s::splat(0.0);
        let mut dy = [zero; DIM];
        let mut jac = [zero; DIM * DIM];
        let mut dfdt = [zero; DIM];
        arm.rhs(x.t, &x.y, &x.ph_lanes, &mut dy);
        arm.jacobian(x.t, &x.y, &x.ph_lanes, &mut jac);
        arm.time_derivative(x.t, &x.y, &x.ph_lanes, &mut dfdt);
        let mut tq = [zero; N_MUSCLES];
        arm.muscle_torques(x.t, &x.y, &x.ph_lanes, &mut tq);
        for l in 0..8 {
            let yl: [f64; DIM] = std::array::from_fn(|k| x.y[k][l]);
            let ph: [MusclePhase; N_MUSCLES] = x.ph[l].clone().try_into().unwrap();
            let (mut f, mut j, mut ft) = ([0.0; DIM], [0.0; DIM * DIM], [0.0; DIM]);
            arm.rhs(x.t[l], &yl, &ph, &mut f);
            Arm::jacobian(&arm, x.t[l], &yl, &ph, &mut j);
            Arm::time_derivative(&arm, x.t[l], &yl, &ph, &mut ft);
            let mut torques = [0.0; N_MUSCLES];
            Arm::muscle_torques(&arm, x.t[l], &yl, &ph, &mut torques);
            for i in 0..DIM {
                assert_eq!(bits(dy[i][l]), bits(f[i]), "f_{i}, lane {l}");
                assert_eq!(bits(dfdt[i][l]), bits(ft[i]), "df_{i}/dt, lane {l}");
                for c in 0..DIM {
                    assert_eq!(
                        bits(jac[i + c * DIM][l]),
                        bits(j[i + c * DIM]),
                        "J[{i}][{c}], lane {l}"
                    );
                }
            }
            for k in 0..N_MUSCLES {
                assert_eq!(bits(tq[k][l]), bits(torques[k]), "torque {k}, lane {l}");
            }
        }
    }
}

#[test]
fn muscle_torques_at_many_instants_equal_one_at_a_time() {
    // 19 instants: two full lane groups and a short one.
    let m = bundled();
    let arm = Arm::from_model(&m).unwrap();
    let mut rng = Rng(5);
    let times: Vec<f64> = (0..19).map(|_| rng.range(0.0, 0.6)).collect();
    let states: Vec<f64> = times
        .iter()
        .flat_map(|_| random_state(&m, &mut rng))
        .collect();
    let phases: Vec<Vec<MusclePhase>> = times
        .iter()
        .map(|&t| random_phases(&m, t, &mut rng))
        .collect();
    let refs: Vec<&[MusclePhase]> = phases.iter().map(|p| p.as_slice()).collect();
    let mut many = vec![f64::NAN; times.len() * N_MUSCLES];
    arm.muscle_torques_at(&times, &states, &refs, &mut many);
    for (k, &t) in times.iter().enumerate() {
        let mut one = [0.0; N_MUSCLES];
        ArmDynamics::muscle_torques(
            &arm,
            t,
            &states[k * DIM..(k + 1) * DIM],
            &phases[k],
            &mut one,
        );
        for i in 0..N_MUSCLES {
            assert_eq!(
                many[k * N_MUSCLES + i].to_bits(),
                one[i].to_bits(),
                "instant {k}, muscle {i}"
            );
        }
    }
}

#[test]
fn ball_motion_in_lanes_equals_one_state_at_a_time() {
    let m = bundled();
    let chain = runtime::model::kinematics::Chain::from_model(&m);
    let mut rng = Rng(9);
    for _ in 0..50 {
        let ys: Vec<Vec<f64>> = (0..8).map(|_| random_state(&m, &mut rng)).collect();
        let (p, v) = chain.ball_lanes::<8>(|i| lanes::F64s::from_fn(|l| ys[l][i]));
        for (l, y) in ys.iter().enumerate() {
            let (p1, v1) = chain.ball(y);
            for d in 0..2 {
                assert_eq!(p[d][l].to_bits(), p1[d].to_bits(), "position {d}, lane {l}");
                assert_eq!(v[d][l].to_bits(), v1[d].to_bits(), "velocity {d}, lane {l}");
            }
        }
    }
}
