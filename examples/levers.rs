//! The levers of throws per second, measured side by side on the same varied throws:
//! each solver setting's worst range error (against Rodas5P at rtol 1e-12), its work per
//! throw (accepted and rejected steps, f and J evaluations: deterministic, so they compare
//! across runs on a noisy machine) and its time in SIMD lanes (best of a few passes).
//!
//! ```text
//! cargo run --release --example levers -- [throws] [work] [controller | joints | release]
//! ```
//!
//! Without a mode: the restart step, the method and the weights of the error norm per
//! kind of state. `controller`: the step-size controller's constants (`Options::safety`,
//! `fac_min`, `fac_max`); `joints`: each joint's states weighted by its reach; both at a
//! ladder of tolerances, so that each setting can be read at the tolerance where its
//! worst throw is within 1 mm.
//!
//! `release`: where the worst throws' range errors come from, at rtol 1e-4: for the
//! five worst throws and five about the median, the state error at the release sample in
//! units of the error norm's scale (`atol + rtol·|y|`), its RMS (the norm the step
//! control bounds) and its largest components.
//!
//! The throws are `throwsim bench`'s: the spec's schedule with every onset and offset
//! moved by up to ±20 ms (fixed seed).

use std::time::Instant;

use model_spec::Model;
use rosenbrock::{Method, Options, RestartStep, Rosenbrock, Tolerance};
use runtime::model::generated::arm::{Arm, DIM, N_JOINTS};
use runtime::simulate::lanes::simulate_many;
use runtime::simulate::throw::{simulate, Detail, Throw};

fn throws(models: &[&Model], s: &Rosenbrock) -> Vec<Throw> {
    simulate_many(models, s)
        .into_iter()
        .map(|r| r.expect("a varied throw integrates"))
        .collect()
}

/// Tolerances per state: state k's rtol and atol at `factor(k)` times `rtol` and
/// `rtol`/100 (the error norm's weights per state).
fn per_state(method: Method, rtol: f64, factor: impl Fn(usize) -> f64) -> Rosenbrock {
    let tol = |scale: f64| Tolerance::PerComponent((0..DIM).map(|k| scale * factor(k)).collect());
    Rosenbrock::new(
        method,
        Options {
            rtol: tol(rtol),
            atol: tol(rtol * 1e-2),
            ..Options::default()
        },
    )
}

/// The factor of state k for the joint angles at `angle`, the joint velocities at
/// `velocity` and the CC angles at `cc`.
fn by_kind([angle, velocity, cc]: [f64; 3]) -> impl Fn(usize) -> f64 {
    move |k| {
        if k < N_JOINTS {
            angle
        } else if k < 2 * N_JOINTS {
            velocity
        } else {
            cc
        }
    }
}

/// The first levers: the restart step, the method, the weights per kind of state.
fn first_levers() -> Vec<(String, Rosenbrock)> {
    let with = |method, rtol, restart_step| {
        Rosenbrock::new(
            method,
            Options {
                restart_step,
                ..Options::with_rtol(rtol)
            },
        )
    };
    let mut settings = Vec::new();
    for rtol in [1e-8, 1e-6, 2e-5, 5e-5, 1e-4, 2e-4] {
        for (name, restart) in [
            ("heuristic", RestartStep::Heuristic),
            ("carried", RestartStep::Carry),
        ] {
            settings.push((
                format!("Rodas5P rtol {rtol:e}, {name} restart step"),
                with(Method::Rodas5P, rtol, restart),
            ));
        }
    }
    for rtol in [2e-5, 5e-5, 1e-4] {
        settings.push((
            format!("Rodas4 rtol {rtol:e}"),
            with(Method::Rodas4, rtol, RestartStep::Heuristic),
        ));
    }
    for (what, factors) in [
        ("CC angles at 10×", [1.0, 1.0, 10.0]),
        ("CC angles at 100×", [1.0, 1.0, 100.0]),
        ("joint angles at 10×", [10.0, 1.0, 1.0]),
        ("joint angles at 10×, velocities at 0.5×", [10.0, 0.5, 1.0]),
        ("velocities at 0.5×, CC angles at 2×", [1.0, 0.5, 2.0]),
    ] {
        for rtol in [5e-5, 1e-4] {
            settings.push((
                format!("Rodas5P rtol {rtol:e}, {what} the tolerance"),
                per_state(Method::Rodas5P, rtol, by_kind(factors)),
            ));
        }
    }
    settings
}

/// The tolerances of the ladder on which a setting is read by its worst throw.
const LADDER: [f64; 5] = [3e-5, 5e-5, 7e-5, 1e-4, 1.5e-4];

/// `controller`: the step-size controller's constants (safety, h_new/h bounds).
fn controller_levers() -> Vec<(String, Rosenbrock)> {
    let mut settings = Vec::new();
    for (safety, fac_min, fac_max) in [
        (0.9, 0.2, 6.0),
        (0.8, 0.2, 6.0),
        (0.95, 0.2, 6.0),
        (0.9, 0.2, 2.0),
        (0.9, 0.2, 3.0),
        (0.9, 0.1, 6.0),
        (0.9, 0.5, 6.0),
    ] {
        for rtol in LADDER {
            settings.push((
                format!(
                    "Rodas5P rtol {rtol:e}, safety {safety}, h_new/h in [{fac_min}, {fac_max}]"
                ),
                Rosenbrock::new(
                    Method::Rodas5P,
                    Options {
                        safety,
                        fac_min,
                        fac_max,
                        ..Options::with_rtol(rtol)
                    },
                ),
            ));
        }
    }
    settings
}

/// `joints`: each joint's angle and velocity weighted by its reach, the straight arm's
/// length from the joint to the fingertips (an angle error at joint k moves the hand by
/// about reach[k] times it): joint k at (reach[0]/reach[k])^power times the tolerance,
/// the CC angles at 1.
fn joint_levers(base: &Model) -> Vec<(String, Rosenbrock)> {
    let reach: Vec<f64> = (0..N_JOINTS)
        .map(|k| base.segments[k..].iter().map(|s| s.length_m).sum())
        .collect();
    // A muscle's CC angle goes with its own joint's (`muscles`) or at 1.
    let own_joint: Vec<usize> = base.muscles.iter().map(|m| m.joint).collect();
    let mut settings = Vec::new();
    for (power, muscles) in [(0.5, false), (1.0, false), (2.0, false), (1.0, true)] {
        let factor: Vec<f64> = reach.iter().map(|r| (reach[0] / r).powf(power)).collect();
        let shown: Vec<String> = factor.iter().map(|f| format!("{f:.2}")).collect();
        let with = if muscles { " and their muscles" } else { "" };
        for rtol in LADDER {
            let (factor, own_joint) = (factor.clone(), own_joint.clone());
            settings.push((
                format!(
                    "Rodas5P rtol {rtol:e}, joints{with} at [{}] × the tolerance",
                    shown.join(", ")
                ),
                per_state(Method::Rodas5P, rtol, move |k| {
                    if k < 2 * N_JOINTS {
                        factor[k % N_JOINTS]
                    } else if muscles {
                        factor[own_joint[k - 2 * N_JOINTS]]
                    } else {
                        1.0
                    }
                }),
            ));
        }
    }
    settings
}

/// The `release` mode (module docs): the state error at release of the worst and the
/// median throws at `rtol`, against the same throws by `reference` (`tight` their
/// summaries).
fn release_errors(models: &[Model], reference: &Rosenbrock, tight: &[Throw], rtol: f64) {
    let loose = Rosenbrock::new(Method::Rodas5P, Options::with_rtol(rtol));
    // The error norm's own scale, atol + rtol·|y|, per state.
    let (atol, rtol_of) = (&loose.options().atol, &loose.options().rtol);
    let refs: Vec<&Model> = models.iter().collect();
    let mut by_error: Vec<(f64, usize)> = throws(&refs, &loose)
        .iter()
        .zip(tight)
        .enumerate()
        .map(|(i, (a, b))| ((a.range_m - b.range_m).abs(), i))
        .collect();
    by_error.sort_by(|a, b| b.0.total_cmp(&a.0));
    let median = by_error.len() / 2;
    let arm = &models[0];
    let name = |k: usize| match k {
        k if k < N_JOINTS => format!("{} angle", arm.segments[k].name),
        k if k < 2 * N_JOINTS => format!("{} velocity", arm.segments[k - N_JOINTS].name),
        k => format!("{} CC angle", arm.muscles[k - 2 * N_JOINTS].name),
    };
    println!(
        "{} varied throws at rtol {rtol:e}; state error at the release sample \
         in units of atol + rtol·|y|\n",
        models.len()
    );
    println!("| throw | range error (mm) | release (s) | RMS | largest components |");
    println!("|---|---:|---:|---:|---|");
    let picked = (0..5)
        .chain(median.saturating_sub(2)..median + 3)
        .filter(|&r| r < by_error.len());
    for (range_error, i) in picked.map(|r| by_error[r]) {
        let m = &models[i];
        let arm = Arm::from_model(m).expect("the bundled arm's structure");
        let detail = Detail::Trajectory { per_interval: 1 };
        let run = |s: &Rosenbrock| {
            simulate(m, arm.clone(), &m.schedule, s, detail).expect("a varied throw integrates")
        };
        let (a, b) = (run(&loose), run(reference));
        let (ta, tb) = (
            a.trajectory.as_ref().expect("kept"),
            b.trajectory.as_ref().expect("kept"),
        );
        let k = b.release_sample;
        let scaled: Vec<f64> = ta
            .state(k)
            .iter()
            .zip(tb.state(k))
            .enumerate()
            .map(|(c, (got, want))| (got - want) / (atol.at(c) + rtol_of.at(c) * want.abs()))
            .collect();
        let rms = (scaled.iter().map(|x| x * x).sum::<f64>() / scaled.len() as f64).sqrt();
        let mut order: Vec<usize> = (0..scaled.len()).collect();
        order.sort_by(|&p, &q| scaled[q].abs().total_cmp(&scaled[p].abs()));
        let largest: Vec<String> = order[..3]
            .iter()
            .map(|&c| format!("{} {:+.2}", name(c), scaled[c]))
            .collect();
        println!(
            "| {i} | {:.3} | {:.3} | {rms:.2} | {} |",
            range_error * 1e3,
            tb.times_s[k],
            largest.join(", ")
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args
        .first()
        .map_or(256, |s| s.parse().expect("a number of throws"));
    // `work`: one pass each and no timing, for a machine too busy to time on.
    let timed = !args.iter().any(|a| a == "work");
    let mode = args
        .iter()
        .skip(1)
        .find(|a| *a != "work")
        .map(String::as_str);
    let (_, _, base) = model_spec::load_default().expect("the bundled arm loads");
    let models = runtime::study::batch::varied(&base, n, runtime::study::batch::VARIED_JITTER_S);
    let refs: Vec<&Model> = models.iter().collect();
    let reference = Rosenbrock::new(Method::Rodas5P, Options::with_rtol(1e-12));
    let tight = throws(&refs, &reference);
    let settings = match mode {
        None => first_levers(),
        Some("controller") => controller_levers(),
        Some("joints") => joint_levers(&base),
        Some("release") => return release_errors(&models, &reference, &tight, 1e-4),
        Some(other) => panic!("unknown mode {other:?}: controller, joints or release"),
    };

    println!("{n} varied throws; range error against Rodas5P at rtol 1e-12\n");
    println!(
        "| setting | worst error (mm) | 99th percentile | median | steps (rejected) | f evals | J evals | throws/s in lanes |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for (name, s) in &settings {
        let mut best = f64::INFINITY;
        let mut got = Vec::new();
        for _ in 0..if timed { 3 } else { 1 } {
            let started = Instant::now();
            got = throws(&refs, s);
            best = best.min(started.elapsed().as_secs_f64());
        }
        let mut errors: Vec<f64> = got
            .iter()
            .zip(&tight)
            .map(|(a, b)| (a.range_m - b.range_m).abs())
            .collect();
        errors.sort_by(f64::total_cmp);
        let worst = errors[errors.len() - 1];
        let p99 = errors[errors.len() * 99 / 100];
        let median = errors[errors.len() / 2];
        let mean = |f: &dyn Fn(&Throw) -> usize| {
            got.iter().map(f).sum::<usize>() as f64 / got.len() as f64
        };
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.0} ({:.0}) | {:.0} | {:.0} | {} |",
            worst * 1e3,
            p99 * 1e3,
            median * 1e3,
            mean(&|t| t.work.steps_accepted + t.work.steps_rejected),
            mean(&|t| t.work.steps_rejected),
            mean(&|t| t.work.rhs_evals),
            mean(&|t| t.work.jacobian_evals),
            if timed {
                format!("{:.0}", n as f64 / best)
            } else {
                "-".to_string()
            }
        );
    }
}
