//! Stack (const N, nalgebra SMatrix) against heap (nalgebra DMatrix) storage on the
//! Brusselator at 12, 50 and 100 states, Rodas5P at rtol 1e-6 over t ∈ [0, 1]. The
//! stack path exists only for sizes fixed at compile time, hence the macro. With the
//! `faer` feature, also the faer dense backend (`linalg::Faer`, `integrate_with`).
//!
//! ```text
//! cargo bench -p rosenbrock --bench sizes
//! cargo bench -p rosenbrock --features faer --bench sizes
//! ```

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rosenbrock::{problems, Method, Options, Rosenbrock};
use std::hint::black_box;

macro_rules! size {
    ($group:expr, $grid:literal) => {{
        const N: usize = 2 * $grid;
        let p = problems::brusselator($grid);
        let solver = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-6, 1e-8));
        $group.bench_function(BenchmarkId::new("heap", N), |b| {
            b.iter(|| {
                let mut sys = p.system.clone();
                let mut y = p.y0.clone();
                solver
                    .integrate(&mut sys, 0.0, &mut y, 1.0, &[], |_, _| {})
                    .unwrap();
                black_box(y)
            })
        });
        $group.bench_function(BenchmarkId::new("stack", N), |b| {
            b.iter(|| {
                let mut sys = p.system.clone();
                let mut y: [f64; N] = p.y0.clone().try_into().unwrap();
                solver
                    .integrate_sized(&mut sys, 0.0, &mut y, 1.0, &[], |_, _| {})
                    .unwrap();
                black_box(y)
            })
        });
        #[cfg(feature = "faer")]
        $group.bench_function(BenchmarkId::new("faer", N), |b| {
            b.iter(|| {
                let mut sys = p.system.clone();
                let mut y = p.y0.clone();
                solver
                    .integrate_with::<rosenbrock::linalg::Faer, _, _>(
                        &mut sys,
                        0.0,
                        &mut y,
                        1.0,
                        &[],
                        |_, _| {},
                    )
                    .unwrap();
                black_box(y)
            })
        });
    }};
}

fn sizes(c: &mut Criterion) {
    let mut group = c.benchmark_group("brusselator");
    group.sample_size(10);
    size!(group, 6);
    size!(group, 25);
    size!(group, 50);
    group.finish();
}

criterion_group!(benches, sizes);
criterion_main!(benches);
