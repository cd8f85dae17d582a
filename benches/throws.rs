//! Throws per second of the bundled arm, end to end (integration, 1 ms sampling,
//! release, limits): per method and tolerance, generated against hand-written, and a
//! batch of 1024 varied throws in SIMD lanes and one at a time, and a 4,913-throw batch
//! (Chapter 3's SHORT1) on 1 and 2 threads. The range error each
//! configuration reaches is printed beside it (against Rodas5P at rtol 1e-12): a speed
//! is only meaningful with its accuracy.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::model::generated::arm::Arm;
use runtime::model::reference::ReferenceArm;
use runtime::simulate::lanes::simulate_many;
use runtime::simulate::throw::{simulate, Detail};
use runtime::study::batch::{self, Progress, RunOptions};
use runtime::study::experiment::{parse_experiment, Plan};

fn solver(method: Method, rtol: f64) -> Rosenbrock {
    Rosenbrock::new(method, Options::with_rtol(rtol))
}

/// The range of one throw, integrated on its own.
fn one(m: &model_spec::Model, s: &Rosenbrock) -> f64 {
    simulate(
        m,
        Arm::from_model(m).unwrap(),
        &m.schedule,
        s,
        Detail::Summary,
    )
    .unwrap()
    .range_m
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

    // Many throws in SIMD lanes (what `batch` and `throwsim bench` run): 1024 schedules
    // around the optimum, every activation time moved by up to ±20 ms. Criterion's
    // throughput line gives throws per second; the worst range error over the 1024 is
    // printed beside it.
    let varied = runtime::study::batch::varied(&m, 1024, runtime::study::batch::VARIED_JITTER_S);
    let refs: Vec<&model_spec::Model> = varied.iter().collect();
    let tight = solver(Method::Rodas5P, 1e-12);
    let exact: Vec<f64> = varied.iter().map(|v| one(v, &tight)).collect();
    let mut g = c.benchmark_group("1024 varied throws");
    g.throughput(Throughput::Elements(refs.len() as u64));
    g.sample_size(20);
    for (method, rtol, lanes) in [
        (Method::Rodas5P, 5e-5, true),
        (Method::Rodas5P, 1e-4, true),
        (Method::Rodas5P, 5e-5, false),
    ] {
        let s = solver(method, rtol);
        let got: Vec<f64> = if lanes {
            simulate_many(&refs, &s)
                .into_iter()
                .map(|t| t.unwrap().range_m)
                .collect()
        } else {
            varied.iter().map(|v| one(v, &s)).collect()
        };
        let worst = got
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let how = if lanes {
            format!("{} SIMD lanes", runtime::simulate::lanes::LANES)
        } else {
            "one at a time".into()
        };
        let label = format!("{method:?} rtol {rtol:e}, {how} (worst range error {worst:.1e} m)");
        eprintln!("{label}");
        g.bench_function(label, |b| {
            b.iter(|| -> f64 {
                if lanes {
                    simulate_many(&refs, &s)
                        .into_iter()
                        .map(|t| t.unwrap().range_m)
                        .sum()
                } else {
                    varied.iter().map(|v| one(v, &s)).sum()
                }
            })
        });
    }
    g.finish();

    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = root.join("experiments/chapter3/SHORT1.ron");
    let mut exp = parse_experiment(&std::fs::read_to_string(&file).unwrap(), &file).unwrap();
    exp.solver.rtol = 5e-5;
    let plan = Plan::new(exp, file.parent().unwrap()).unwrap();
    // The accuracy of this batch: every 77th throw against rtol 1e-12.
    let fast = runtime::study::experiment::solver_of(&plan.experiment).unwrap();
    let worst = (0..plan.len())
        .step_by(77)
        .filter_map(|i| {
            let m = plan.model(i).ok()?;
            Some((one(&m, &fast) - one(&m, &tight)).abs())
        })
        .fold(0.0, f64::max);
    let dir = std::env::temp_dir().join(format!("throwsim-bench-{}", std::process::id()));
    let name = format!(
        "4,913-throw batch (SHORT1, Rodas5P rtol 5e-5, {} SIMD lanes; worst range error of 64 throws {worst:.1e} m)",
        runtime::simulate::lanes::LANES
    );
    eprintln!("{name}");
    let mut g = c.benchmark_group(name);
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
