//! The table of docs/gradients.md: d range / d time of the bundled arm's throw, exact
//! (forward sensitivities at rtol 1e-10) against central differences of whole throws
//! (rtol 1e-12, steps of ±10 µs; one-sided, of second order, for onsets at t = 0), for
//! the spec's schedule and one with every time moved; then, for the moved schedule, the
//! worst time at loose tolerances with and without the derivatives in the error norm.
//!
//! `cargo run --release --example gradient_check`

use std::path::Path;

use model_spec::Activation;
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::model::generated::arm::Arm;
use runtime::simulate::gradient::{schedule_times, simulate_with_gradient, GradientSteps};
use runtime::simulate::throw::{simulate, Detail};

fn main() {
    let m = model_spec::load_str(model_spec::BUNDLED_ARM, Path::new("arm.ron"))
        .unwrap()
        .1;
    let solver = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-10, 1e-12));
    let reference = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-12, 1e-14));
    let mut moved = m.schedule.clone();
    // SE, SF, EE, EF, WF, WE: each time moved by a few ms, the onsets at 0 to 5 ms.
    moved[0] = vec![Activation::full(0.195, None)];
    moved[1] = vec![Activation::full(0.005, Some(0.11))];
    moved[2] = vec![Activation::full(0.275, None)];
    moved[3] = vec![Activation::full(0.004, Some(0.22))];
    moved[4] = vec![Activation::full(0.262, None)];
    moved[5] = vec![Activation::full(0.055, Some(0.26))];
    for (label, schedule) in [("the spec's schedule", &m.schedule), ("moved", &moved)] {
        let g = simulate_with_gradient(
            &m,
            Arm::from_model(&m).unwrap(),
            schedule,
            &solver,
            GradientSteps::Controlled,
            &[],
        )
        .unwrap();
        println!("\n{label}: range {:.4} m\n", g.throw.range_m);
        println!("| time | at (s) | exact d range/dt (m/s) | difference quotient (m/s) | relative difference |");
        println!("| --- | ---: | ---: | ---: | ---: |");
        for (t, d) in schedule_times(schedule).iter().zip(&g.times) {
            let Some(exact) = d.d_range_m_per_s else {
                println!(
                    "| `{}` | {:.3} | — ({}) | | |",
                    d.name,
                    d.value_s,
                    d.why_not.unwrap_or("")
                );
                continue;
            };
            let h = 1e-5;
            let at = |x: f64| {
                let mut s = schedule.clone();
                t.set(&mut s, x);
                simulate(
                    &m,
                    Arm::from_model(&m).unwrap(),
                    &s,
                    &reference,
                    Detail::Summary,
                )
                .unwrap()
            };
            // An onset at 0 can only move later: the one-sided second-order difference.
            let (cd, same) = if d.one_sided {
                let (a, b, c) = (at(0.0), at(h), at(2.0 * h));
                let same = [&a, &b, &c]
                    .iter()
                    .all(|t| t.release_sample == g.throw.release_sample);
                (
                    (-3.0 * a.range_m + 4.0 * b.range_m - c.range_m) / (2.0 * h),
                    same,
                )
            } else {
                let (hi, lo) = (at(d.value_s + h), at(d.value_s - h));
                let same = hi.release_sample == g.throw.release_sample
                    && lo.release_sample == g.throw.release_sample;
                ((hi.range_m - lo.range_m) / (2.0 * h), same)
            };
            println!(
                "| `{}` | {:.3} | {exact:+.6}{} | {cd:+.6}{} | {:.1e} |",
                d.name,
                d.value_s,
                if d.one_sided { " (to later)" } else { "" },
                if same { "" } else { " (release moves)" },
                (exact - cd).abs() / cd.abs().max(1.0)
            );
        }
    }

    // docs/gradients.md, "The step control": the moved schedule's gradient at loose
    // tolerances, with the values alone choosing the steps and with the derivatives in
    // the error norm, against the converged one (rtol 1e-13).
    let at = |rtol: f64, steps| {
        let s = Rosenbrock::new(Method::Rodas5P, Options::tolerances(rtol, rtol * 1e-2));
        simulate_with_gradient(&m, Arm::from_model(&m).unwrap(), &moved, &s, steps, &[])
            .unwrap()
            .times
    };
    let converged = at(1e-13, GradientSteps::Controlled);
    println!("\nmoved, against rtol 1e-13:\n");
    println!("| rtol | steps chosen by | worst time | its d range/dt (m/s) | converged (m/s) | relative error |");
    println!("| --- | --- | --- | ---: | ---: | ---: |");
    for rtol in [1e-6, 1e-8] {
        for (steps, label) in [
            (GradientSteps::ValuesOnly, "the values alone"),
            (GradientSteps::Controlled, "values and derivatives"),
        ] {
            let got = at(rtol, steps);
            let (worst, err) = got
                .iter()
                .zip(&converged)
                .map(|(a, b)| {
                    let (a, b) = (a.d_range_m_per_s.unwrap(), b.d_range_m_per_s.unwrap());
                    (a, b, (a - b).abs() / b.abs().max(1.0))
                })
                .enumerate()
                .fold(
                    (0, 0.0),
                    |w, (k, (_, _, e))| if e > w.1 { (k, e) } else { w },
                );
            println!(
                "| {rtol:e} | {label} | `{}` | {:+.4} | {:+.4} | {err:.1e} |",
                got[worst].name,
                got[worst].d_range_m_per_s.unwrap(),
                converged[worst].d_range_m_per_s.unwrap()
            );
        }
    }
}
