//! The exact derivative of a throw's range with respect to its schedule's times against
//! central differences of whole throws at a tight tolerance, on random schedules where
//! the release sample does not jump; and the throw that comes with it is the plain one.

mod common;

use model_spec::{Activation, Model};
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::model::generated::arm::Arm;
use runtime::model::schedule::Schedule;
use runtime::simulate::gradient::{schedule_times, simulate_with_gradient, GradientSteps};
use runtime::simulate::throw::{simulate, Detail, Throw};

use common::{bundled, Rng};

fn plain(m: &Model, schedule: &Schedule, solver: &Rosenbrock) -> Throw {
    simulate(
        m,
        Arm::from_model(m).unwrap(),
        schedule,
        solver,
        Detail::Summary,
    )
    .unwrap()
}

/// A schedule of the bundled arm's shape (agonists on, antagonists on and off), its
/// times drawn at random away from 0 and from each other.
fn random_schedule(rng: &mut Rng) -> Schedule {
    let agonist = |rng: &mut Rng| vec![Activation::full(rng.range(0.12, 0.3), None)];
    let antagonist = |rng: &mut Rng| {
        let on = rng.range(0.004, 0.06);
        vec![Activation::full(on, Some(on + rng.range(0.05, 0.2)))]
    };
    // SE, SF, EE, EF, WF, WE.
    vec![
        agonist(rng),
        antagonist(rng),
        agonist(rng),
        antagonist(rng),
        agonist(rng),
        antagonist(rng),
    ]
}

#[test]
fn the_gradient_matches_central_differences_of_whole_throws() {
    let m = bundled();
    let solver = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-10, 1e-12));
    let reference = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-12, 1e-14));
    let mut rng = Rng(16);
    let (mut compared, mut kinks, mut worst) = (0, 0, 0.0f64);
    for _ in 0..3 {
        let schedule = random_schedule(&mut rng);
        let g = simulate_with_gradient(
            &m,
            Arm::from_model(&m).unwrap(),
            &schedule,
            &solver,
            GradientSteps::Controlled,
        )
        .unwrap();
        for (t, d) in schedule_times(&schedule).iter().zip(&g.times) {
            let x = t.value(&schedule);
            // Central differences of whole throws at rtol 1e-12, whose noise (about
            // rtol·range/h) is then well below 1e-4 relative for h = 10 µs; one with 2h
            // tells whether the range is smooth at that scale (no kink nearby).
            let h = 1e-5;
            let at = |x: f64| {
                let mut s = schedule.clone();
                t.set(&mut s, x);
                plain(&m, &s, &reference)
            };
            let throws = [at(x + 2.0 * h), at(x + h), at(x - h), at(x - 2.0 * h)];
            if throws
                .iter()
                .any(|t| t.release_sample != g.throw.release_sample)
            {
                continue; // the release jumps: not differentiable there.
            }
            let cd = (throws[1].range_m - throws[2].range_m) / (2.0 * h);
            let cd2 = (throws[0].range_m - throws[3].range_m) / (4.0 * h);
            if (cd - cd2).abs() > 1e-5 * cd.abs().max(1.0) {
                kinks += 1;
                continue; // a kink within 20 µs.
            }
            let got = d
                .d_range_m_per_s
                .expect("times away from 0 have a derivative");
            let rel = (got - cd).abs() / cd.abs().max(1.0);
            worst = worst.max(rel);
            assert!(
                rel < 1e-4,
                "{}: d range/dt = {got} m/s, central difference {cd} m/s (relative {rel:.1e})",
                d.name
            );
            compared += 1;
        }
    }
    eprintln!(
        "{compared} derivatives compared, worst relative difference {worst:.2e}; {kinks} skipped near a kink"
    );
    assert!(
        compared >= 20,
        "only {compared} derivatives could be compared"
    );
}

#[test]
fn with_the_values_steps_the_differentiated_solve_is_the_plain_throws() {
    let m = bundled();
    let solver = Rosenbrock::new(Method::Rodas5P, Options::with_rtol(1e-4));
    let g = simulate_with_gradient(
        &m,
        Arm::from_model(&m).unwrap(),
        &m.schedule,
        &solver,
        GradientSteps::ValuesOnly,
    )
    .unwrap();
    let p = plain(&m, &m.schedule, &solver);
    assert_eq!(g.throw.range_m.to_bits(), p.range_m.to_bits());
    // One solve for the nine times, with the plain throw's steps and evaluations.
    assert_eq!(g.solves, 1);
    assert_eq!(g.work, p.work);
    // The thesis optimum's nine times, two of them at t = 0 (derivatives to later times).
    let names: Vec<&str> = g.times.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "SE.on_s", "SF.on_s", "SF.off_s", "EE.on_s", "EF.on_s", "EF.off_s", "WF.on_s",
            "WE.on_s", "WE.off_s"
        ]
    );
    for t in &g.times {
        assert!(t.d_range_m_per_s.is_some(), "{t:?}");
        assert_eq!(t.one_sided, t.value_s == 0.0, "{t:?}");
    }
}

#[test]
fn an_onset_at_the_start_gets_its_derivative_to_later_times() {
    // The spec's schedule starts SF and EF at t = 0. A later onset leaves the muscle
    // passive until it comes on: the jump term of a breakpoint at the start.
    let m = bundled();
    let solver = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-10, 1e-12));
    let reference = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-12, 1e-14));
    let g = simulate_with_gradient(
        &m,
        Arm::from_model(&m).unwrap(),
        &m.schedule,
        &solver,
        GradientSteps::Controlled,
    )
    .unwrap();
    let mut compared = 0;
    for (t, d) in schedule_times(&m.schedule).iter().zip(&g.times) {
        if !d.one_sided {
            continue;
        }
        let h = 1e-5;
        let at = |x: f64| {
            let mut s = m.schedule.clone();
            t.set(&mut s, x);
            plain(&m, &s, &reference).range_m
        };
        // The second-order one-sided difference.
        let fd = (-3.0 * at(0.0) + 4.0 * at(h) - at(2.0 * h)) / (2.0 * h);

        let got = d.d_range_m_per_s.unwrap();
        let rel = (got - fd).abs() / fd.abs().max(1.0);
        eprintln!(
            "{}: {got} m/s, one-sided difference {fd} m/s ({rel:.1e})",
            d.name
        );
        assert!(rel < 1e-4, "{}: {got} against {fd}", d.name);
        compared += 1;
    }
    assert_eq!(compared, 2);
}

#[test]
fn at_a_loose_tolerance_the_gradient_needs_its_own_error_control() {
    let m = bundled();
    let schedule = random_schedule(&mut Rng(16));
    let gradient = |rtol: f64, steps| {
        let solver = Rosenbrock::new(Method::Rodas5P, Options::tolerances(rtol, rtol * 1e-2));
        simulate_with_gradient(&m, Arm::from_model(&m).unwrap(), &schedule, &solver, steps)
            .unwrap()
            .times
            .iter()
            .map(|t| t.d_range_m_per_s.unwrap())
            .collect::<Vec<f64>>()
    };
    let converged = gradient(1e-12, GradientSteps::Controlled);
    let worst = |g: &[f64]| {
        g.iter()
            .zip(&converged)
            .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
            .fold(0.0, f64::max)
    };
    let controlled = worst(&gradient(1e-6, GradientSteps::Controlled));
    let values_only = worst(&gradient(1e-6, GradientSteps::ValuesOnly));
    eprintln!("rtol 1e-6: worst relative error {controlled:.1e} controlled, {values_only:.1e} by the values' steps");
    assert!(controlled < 1e-3, "{controlled}");
    assert!(values_only > 0.1, "{values_only}");
}
