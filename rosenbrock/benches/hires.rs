//! Each method on HIRES (8 states, stack storage) at three tolerances.
//!
//! ```text
//! cargo bench -p rosenbrock --bench hires
//! ```

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rosenbrock::{problems, Method, Options, Rosenbrock};
use std::hint::black_box;

fn hires(c: &mut Criterion) {
    let p = problems::hires();
    let mut group = c.benchmark_group("hires");
    group.sample_size(20);
    for method in Method::ALL {
        for rtol in [1e-4, 1e-6, 1e-8] {
            let solver = Rosenbrock::new(method, Options::tolerances(rtol, rtol * 1e-4));
            let id = BenchmarkId::new(method.tableau().name, format!("{rtol:e}"));
            group.bench_function(id, |b| {
                b.iter(|| {
                    let mut sys = p.system.clone();
                    let mut y = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0057];
                    solver
                        .integrate_sized(&mut sys, p.t0, &mut y, p.t_end, &[], |_, _| {})
                        .unwrap();
                    black_box(y)
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, hires);
criterion_main!(benches);
