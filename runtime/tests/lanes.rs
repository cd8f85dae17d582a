//! Throws integrated in SIMD lanes (`runtime::lane_throws`) against the same throws one at
//! a time (`runtime::throw::simulate`): every number equal, bit for bit, whatever the
//! lanes share a run with.

mod common;

use model_spec::Model;
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::generated::arm::Arm;
use runtime::lane_throws::{simulate_lanes, simulate_many};
use runtime::throw::{simulate, Detail, Throw, ThrowError};

use common::{bundled, Rng};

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
    Rosenbrock::new(method, Options::tolerances(rtol, rtol * 1e-2))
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
    assert!(err.reason.contains("structure"), "{}", err.reason);
    for (k, i) in [(0, 0), (2, 1), (3, 2)] {
        assert_same(k, &out[k], &scalar(&models[i], &s));
    }
}
