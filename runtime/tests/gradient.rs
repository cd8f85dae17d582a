//! The exact derivative of a throw's range with respect to its schedule's times and to
//! numbers of the spec (`--wrt`) against central differences of whole throws at a tight
//! tolerance, on random schedules where the release sample does not jump; and the throw
//! that comes with it is the plain one.

mod common;

use std::path::Path;

use model_spec::{Activation, Model};
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::model::generated::arm::Arm;
use runtime::model::schedule::Schedule;
use runtime::simulate::gradient::{
    schedule_times, simulate_with_gradient, spec_number, GradientSteps,
};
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

/// Central differences of the range at `x` with steps `h` and `2h` of throws `at(x)`, or
/// `None` where one of the four throws releases at another sample than `release`.
fn central_differences(
    at: impl Fn(f64) -> Throw,
    x: f64,
    h: f64,
    release: usize,
) -> Option<(f64, f64)> {
    let throws = [at(x + 2.0 * h), at(x + h), at(x - h), at(x - 2.0 * h)];
    if throws.iter().any(|t| t.release_sample != release) {
        return None;
    }
    let cd = (throws[1].range_m - throws[2].range_m) / (2.0 * h);
    let cd2 = (throws[0].range_m - throws[3].range_m) / (4.0 * h);
    Some((cd, cd2))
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
            &[],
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
            let Some((cd, cd2)) = central_differences(at, x, h, g.throw.release_sample) else {
                continue; // the release jumps: not differentiable there.
            };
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
        &[],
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
        &[],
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
        simulate_with_gradient(
            &m,
            Arm::from_model(&m).unwrap(),
            &schedule,
            &solver,
            steps,
            &[],
        )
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

/// The bundled spec itself (what `--wrt` paths name).
fn bundled_spec() -> model_spec::ArmSpec {
    model_spec::load_str(model_spec::BUNDLED_ARM, Path::new("arm.ron"))
        .unwrap()
        .0
}

/// Numbers of several kinds: muscle numbers in N·m, rad/s and degrees (Chapter 5's
/// MMAX, VMAX, MXOO and SEXM), a muscle constant, a segment's mass and a joint's
/// viscosity.
const WRT: [&str; 8] = [
    "muscles.SE.mmax_nm",
    "muscles.EE.mvvm_rad_s",
    "muscles.WF.mxoo_deg",
    "muscles.SE.sexm_deg",
    "muscles.EF.pesh",
    "muscle_constants.mver",
    "segments.forearm.mass_kg",
    "segments.hand.joint.viscosity_nm_s_per_rad",
];

#[test]
fn the_gradient_with_respect_to_spec_numbers_matches_central_differences() {
    let spec = bundled_spec();
    let m = bundled();
    let arm = Arm::from_model(&m).unwrap();
    let file = Path::new("arm.ron");
    let wrt: Vec<_> = WRT
        .iter()
        .map(|p| spec_number(&spec, file, &arm, p).unwrap())
        .collect();
    let solver = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-10, 1e-12));
    let reference = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-12, 1e-14));
    let mut rng = Rng(7);
    let (mut compared, mut worst) = (0, 0.0f64);
    for _ in 0..2 {
        let schedule = random_schedule(&mut rng);
        let g = simulate_with_gradient(
            &m,
            arm.clone(),
            &schedule,
            &solver,
            GradientSteps::Controlled,
            &wrt,
        )
        .unwrap();
        assert_eq!(g.wrt.len(), WRT.len());
        for (n, d) in wrt.iter().zip(&g.wrt) {
            assert_eq!(d.path, n.path);
            let h = 1e-4 * n.value.abs().max(1.0);
            let at = |x: f64| {
                let mut s = spec.clone();
                model_spec::apply_override(&mut s, &format!("{}={x:?}", n.path)).unwrap();
                let moved = model_spec::check(&s, file).unwrap();
                plain(&moved, &schedule, &reference)
            };
            let Some((cd, cd2)) = central_differences(at, n.value, h, g.throw.release_sample)
            else {
                continue; // the release jumps: not differentiable there.
            };
            let got = d.d_range.expect("the release sample is the plain throw's");
            let rel = (got - cd).abs() / cd.abs().max(1e-9);
            eprintln!(
                "{}: d range = {got:+.6e}, central difference {cd:+.6e} (2h: {cd2:+.6e}), relative {rel:.1e}",
                n.path
            );
            worst = worst.max(rel);
            assert!(
                rel < 1e-4,
                "{}: d range = {got}, central difference {cd} (relative {rel:.1e})",
                n.path
            );
            compared += 1;
        }
    }
    eprintln!("{compared} derivatives compared, worst relative difference {worst:.2e}");
    assert!(
        compared >= 12,
        "only {compared} derivatives could be compared"
    );
}

#[test]
fn a_spec_number_outside_the_equations_is_refused_with_the_reason() {
    let spec = bundled_spec();
    let m = bundled();
    let arm = Arm::from_model(&m).unwrap();
    let refused = |p: &str| {
        spec_number(&spec, Path::new("arm.ron"), &arm, p)
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        refused("segments.forearm.length_m"),
        "--wrt segments.forearm.length_m: it also changes the release's kinematics (segment \
         lengths, ball, gravity, landing plane), which the gradient holds fixed: only a number \
         that enters the equations of motion alone can be differentiated"
    );
    assert_eq!(
        refused("muscles.SE.torque_limit_nm"),
        "--wrt muscles.SE.torque_limit_nm: it also changes the muscle torque limits, which the \
         gradient holds fixed: only a number that enters the equations of motion alone can be \
         differentiated"
    );
    assert_eq!(
        refused("segments.shoulder.joint.initial_angle_rad"),
        "--wrt segments.shoulder.joint.initial_angle_rad: no element shoulder"
    );
    assert_eq!(
        refused("segments.upper_arm.joint.initial_angle_rad"),
        "--wrt segments.upper_arm.joint.initial_angle_rad: it also changes the initial state, \
         which the gradient holds fixed: only a number that enters the equations of motion \
         alone can be differentiated"
    );
    assert_eq!(
        refused("muscles.SE.mmax"),
        "--wrt muscles.SE.mmax: no field mmax"
    );
    assert_eq!(
        refused("muscles.SE.name"),
        "--wrt muscles.SE.name: not a number"
    );
}

#[test]
fn a_spec_number_in_degrees_moves_its_radian_parameter_by_pi_over_180() {
    let spec = bundled_spec();
    let m = bundled();
    let arm = Arm::from_model(&m).unwrap();
    let n = spec_number(&spec, Path::new("arm.ron"), &arm, "muscles.EE.sexm_deg").unwrap();
    let names = runtime::model::dynamics::DualDynamics::param_names(&arm);
    assert_eq!(n.moves.len(), 1);
    let (k, scale) = n.moves[0];
    assert_eq!(names[k], "ee_sexm_rad");
    assert!(
        (scale - std::f64::consts::PI / 180.0).abs() < 1e-12,
        "{scale}"
    );
}
