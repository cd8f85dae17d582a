//! The cost of a throw's gradient: the bundled arm's throw with the derivatives of its
//! range with respect to the nine on and off times of its schedule (one differentiated
//! solve with the derivatives in the step control, plus the plain throw it reports),
//! against the plain throw at the same tolerance. Central differences would cost two
//! throws per time, 18 plain throws. The ratio of the two lines is the figure
//! docs/gradients.md quotes; the gradient's accuracy against the converged one (rtol
//! 1e-12) is printed beside it.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::model::generated::arm::Arm;
use runtime::simulate::gradient::{simulate_with_gradient, GradientSteps};
use runtime::simulate::throw::{simulate, Detail};

fn solver(rtol: f64) -> Rosenbrock {
    Rosenbrock::new(Method::Rodas5P, Options::with_rtol(rtol))
}

fn bench(c: &mut Criterion) {
    let m = model_spec::load_str(model_spec::BUNDLED_ARM, Path::new("arm.ron"))
        .unwrap()
        .1;
    let arm = Arm::from_model(&m).unwrap();
    let gradient = |s: &Rosenbrock| {
        simulate_with_gradient(&m, arm.clone(), &m.schedule, s, GradientSteps::Controlled).unwrap()
    };
    let converged: Vec<Option<f64>> = gradient(&solver(1e-12))
        .times
        .iter()
        .map(|t| t.d_range_m_per_s)
        .collect();
    let mut g = c.benchmark_group("throw with its gradient (9 schedule times)");
    for rtol in [1e-4, 1e-6] {
        let s = solver(rtol);
        let got = gradient(&s);
        let worst = got
            .times
            .iter()
            .zip(&converged)
            .filter_map(|(t, c)| {
                Some((t.d_range_m_per_s? - c.as_ref()?).abs() / c.as_ref()?.abs().max(1.0))
            })
            .fold(0.0, f64::max);
        let plain = got.throw.work.steps_accepted + got.throw.work.steps_rejected;
        let differentiated = got.work.steps_accepted + got.work.steps_rejected;
        let note = format!(
            "rtol {rtol:e}: worst relative gradient error {worst:.1e}; steps {plain} plain, {differentiated} differentiated"
        );
        eprintln!("{note}");
        g.bench_function(format!("plain throw, rtol {rtol:e}"), |b| {
            b.iter(|| simulate(&m, arm.clone(), &m.schedule, &s, Detail::Summary).unwrap())
        });
        g.bench_function(format!("throw and gradient, rtol {rtol:e} ({note})"), |b| {
            b.iter(|| gradient(&s))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
