//! The cost of a throw's gradient: the bundled arm's throw with the derivatives of its
//! range with respect to the nine on and off times of its schedule (one differentiated
//! solve with the derivatives in the step control, plus the plain throw it reports),
//! against the plain throw at the same tolerance; and with the four Chapter 5 numbers of
//! SE (MMAX, VMAX, MXOO, SEXM: `--wrt`) as well, 13 directions. Central differences would
//! cost two throws per direction, 18 and 26 plain throws. The ratios to the plain line are
//! the figures docs/gradients.md quotes; the gradient's accuracy against the converged
//! one (rtol 1e-12) is printed beside it.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::model::generated::arm::Arm;
use runtime::simulate::gradient::{simulate_with_gradient, spec_number, GradientSteps, SpecNumber};
use runtime::simulate::throw::{simulate, Detail};

fn solver(rtol: f64) -> Rosenbrock {
    Rosenbrock::new(Method::Rodas5P, Options::with_rtol(rtol))
}

fn bench(c: &mut Criterion) {
    let (spec, m) = model_spec::load_str(model_spec::BUNDLED_ARM, Path::new("arm.ron")).unwrap();
    let arm = Arm::from_model(&m).unwrap();
    let se: Vec<SpecNumber> = ["mmax_nm", "mvvm_rad_s", "mxoo_deg", "sexm_deg"]
        .iter()
        .map(|f| {
            spec_number(
                &spec,
                Path::new("arm.ron"),
                &arm,
                &format!("muscles.SE.{f}"),
            )
            .unwrap()
        })
        .collect();
    let gradient = |s: &Rosenbrock, wrt: &[SpecNumber]| {
        simulate_with_gradient(
            &m,
            arm.clone(),
            &m.schedule,
            s,
            GradientSteps::Controlled,
            wrt,
        )
        .unwrap()
    };
    // d range / d direction: the times', then the numbers'.
    let all = |g: &runtime::simulate::gradient::ThrowGradient| -> Vec<Option<f64>> {
        g.times
            .iter()
            .map(|t| t.d_range_m_per_s)
            .chain(g.wrt.iter().map(|n| n.d_range))
            .collect()
    };
    let mut g = c.benchmark_group("throw with its gradient");
    for (what, wrt) in [
        ("9 schedule times", &[][..]),
        ("9 times and 4 numbers of SE", &se[..]),
    ] {
        let converged = all(&gradient(&solver(1e-12), wrt));
        for rtol in [1e-4, 1e-6] {
            let s = solver(rtol);
            let got = gradient(&s, wrt);
            // A time's error against 1 m/s at least (1 mm per ms), a number's relative.
            let nt = got.times.len();
            let worst = all(&got)
                .iter()
                .zip(&converged)
                .enumerate()
                .filter_map(|(k, (d, c))| {
                    let floor = if k < nt { 1.0 } else { 0.0 };
                    Some((d.as_ref()? - c.as_ref()?).abs() / c.as_ref()?.abs().max(floor))
                })
                .fold(0.0, f64::max);
            let plain = got.throw.work.steps_accepted + got.throw.work.steps_rejected;
            let differentiated = got.work.steps_accepted + got.work.steps_rejected;
            let note = format!(
                "rtol {rtol:e}: worst relative gradient error {worst:.1e}; steps {plain} plain, {differentiated} differentiated"
            );
            eprintln!("{what}, {note}");
            if wrt.is_empty() {
                g.bench_function(format!("plain throw, rtol {rtol:e}"), |b| {
                    b.iter(|| simulate(&m, arm.clone(), &m.schedule, &s, Detail::Summary).unwrap())
                });
            }
            g.bench_function(format!("throw and gradient, {what}, {note}"), |b| {
                b.iter(|| gradient(&s, wrt))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
