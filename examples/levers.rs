//! The levers of throws per second, measured side by side on the same varied throws:
//! each solver setting's worst range error (against Rodas5P at rtol 1e-12), its work per
//! throw (accepted and rejected steps, f and J evaluations: deterministic, so they compare
//! across runs on a noisy machine) and its time in SIMD lanes (best of a few passes).
//!
//! ```text
//! cargo run --release --example levers -- [throws] [work]
//! ```
//!
//! The throws are `throwsim bench`'s: the spec's schedule with every onset and offset
//! moved by up to ±20 ms (fixed seed).

use std::time::Instant;

use model_spec::Model;
use rosenbrock::{Method, Options, RestartStep, Rosenbrock, Tolerance};
use runtime::model::generated::arm::{DIM, N_JOINTS};
use runtime::simulate::lanes::simulate_many;
use runtime::simulate::throw::Throw;

fn throws(models: &[&Model], s: &Rosenbrock) -> Vec<Throw> {
    simulate_many(models, s)
        .into_iter()
        .map(|r| r.expect("a varied throw integrates"))
        .collect()
}

/// Per-component tolerances: the joint angles at `angle` times `rtol`, the joint
/// velocities at `velocity` times it and the CC angles at `cc` times it (each with atol =
/// its rtol/100): the error norm weighted by what the range is sensitive to.
fn per_state(method: Method, rtol: f64, [angle, velocity, cc]: [f64; 3]) -> Rosenbrock {
    let tol = |scale: f64| -> Tolerance {
        let v: Vec<f64> = (0..DIM)
            .map(|k| {
                scale
                    * if k < N_JOINTS {
                        angle
                    } else if k < 2 * N_JOINTS {
                        velocity
                    } else {
                        cc
                    }
            })
            .collect();
        Tolerance::PerComponent(v)
    };
    Rosenbrock::new(
        method,
        Options {
            rtol: tol(rtol),
            atol: tol(rtol * 1e-2),
            ..Options::default()
        },
    )
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(256, |s| s.parse().expect("a number of throws"));
    // `work`: one pass each and no timing, for a machine too busy to time on.
    let timed = std::env::args().nth(2).as_deref() != Some("work");
    let (_, _, base) = model_spec::load_default().expect("the bundled arm loads");
    let models = runtime::study::batch::varied(&base, n, runtime::study::batch::VARIED_JITTER_S);
    let refs: Vec<&Model> = models.iter().collect();
    let tight = throws(
        &refs,
        &Rosenbrock::new(Method::Rodas5P, Options::with_rtol(1e-12)),
    );

    let mut settings: Vec<(String, Rosenbrock)> = Vec::new();
    let with = |method, rtol, restart_step| {
        Rosenbrock::new(
            method,
            Options {
                restart_step,
                ..Options::with_rtol(rtol)
            },
        )
    };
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
                per_state(Method::Rodas5P, rtol, factors),
            ));
        }
    }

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
