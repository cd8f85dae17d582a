//! Throws per second of the bundled arm, end to end (integration, 1 ms sampling,
//! release, limits): per method and tolerance, generated against hand-written, and a
//! 4,913-throw batch (Chapter 3's SHORT1) on 1 and 2 threads. The range error each
//! configuration reaches is printed beside it (against Rodas5P at rtol 1e-12): a speed
//! is only meaningful with its accuracy.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::batch::{self, Progress, RunOptions};
use runtime::experiment::{parse_experiment, Plan};
use runtime::generated::arm::Arm;
use runtime::reference::ReferenceArm;
use runtime::throw::{simulate, Detail};

fn solver(method: Method, rtol: f64) -> Rosenbrock {
    Rosenbrock::new(method, Options::tolerances(rtol, rtol * 1e-2))
}

fn bench(c: &mut Criterion) {
    let m = model_spec::load_str(model_spec::BUNDLED_ARM, Path::new("arm.ron"))
        .unwrap()
        .1;
    let throw = |s: &Rosenbrock| {
        simulate(
            &m,
            Arm::from_model(&m).unwrap(),
            &m.schedule,
            s,
            Detail::Summary,
        )
        .unwrap()
    };
    let exact = throw(&solver(Method::Rodas5P, 1e-12)).range_m;

    let mut g = c.benchmark_group("one throw of the bundled arm");
    for (method, rtol) in [
        (Method::Rodas5P, 1e-3),
        (Method::Rodas5P, 1e-4),
        (Method::Rodas5P, 1e-6),
        (Method::Rodas4, 1e-4),
        (Method::Rosenbrock23, 1e-4),
    ] {
        let s = solver(method, rtol);
        let th = throw(&s);
        let label = format!(
            "{method:?} rtol {rtol:e} (range error {:.1e} m, {} steps)",
            (th.range_m - exact).abs(),
            th.work.steps_accepted + th.work.steps_rejected
        );
        eprintln!("{label}");
        g.bench_function(label, |b| b.iter(|| throw(&s)));
    }
    let s = solver(Method::Rodas5P, 1e-3);
    let r = simulate(
        &m,
        ReferenceArm::new(&m).unwrap(),
        &m.schedule,
        &s,
        Detail::Summary,
    )
    .unwrap();
    let label = format!(
        "hand-written model, Rodas5P rtol 1e-3 (range error {:.1e} m)",
        (r.range_m - exact).abs()
    );
    g.bench_function(label, |b| {
        b.iter(|| {
            simulate(
                &m,
                ReferenceArm::new(&m).unwrap(),
                &m.schedule,
                &s,
                Detail::Summary,
            )
            .unwrap()
        })
    });
    g.finish();

    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = root.join("experiments/chapter3/SHORT1.ron");
    let mut exp = parse_experiment(&std::fs::read_to_string(&file).unwrap(), &file).unwrap();
    exp.solver.rtol = 1e-3;
    let plan = Plan::new(exp, file.parent().unwrap()).unwrap();
    let dir = std::env::temp_dir().join(format!("throwsim-bench-{}", std::process::id()));
    let mut g = c.benchmark_group("4,913-throw batch (SHORT1, Rodas5P rtol 1e-3)");
    g.sample_size(10);
    for threads in [1, 2] {
        g.bench_function(format!("{threads} thread(s)"), |b| {
            b.iter(|| {
                let _ = std::fs::remove_dir_all(&dir);
                let o = RunOptions {
                    threads,
                    shard: None,
                    progress: Progress::Quiet,
                };
                batch::run(&plan, &dir.join("b.csv"), &o).unwrap()
            })
        });
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
