//! Work–precision table: for each method and tolerance, the error at the final time
//! against the published reference, the wall time and the work counters.
//!
//! ```text
//! cargo run --release -p rosenbrock --example work_precision
//! ```

use rosenbrock::problems::{self, Problem};
use rosenbrock::{Method, Options, Rosenbrock, System};
use std::time::Instant;

fn table<S: System + Clone>(p: &Problem<S>, tolerances: &[f64]) {
    println!("\n{} on [{}, {}]", p.name, p.t0, p.t_end);
    println!(
        "{:>13} {:>7} {:>12} {:>10} {:>7} {:>5} {:>7} {:>7}",
        "method", "rtol", "max rel err", "time [us]", "steps", "rej", "f", "LU"
    );
    for method in Method::ALL {
        for &rtol in tolerances {
            let solver = Rosenbrock::new(method, Options::tolerances(rtol, rtol * 1e-4));
            // Best of a few runs, so the figure is the solver's and not the machine's.
            let mut best = f64::INFINITY;
            let mut last = None;
            let runs = 5;
            for _ in 0..runs {
                let mut sys = p.system.clone();
                let mut y = p.y0.clone();
                let start = Instant::now();
                let r = solver.integrate(&mut sys, p.t0, &mut y, p.t_end, &[], |_, _| {});
                best = best.min(start.elapsed().as_secs_f64());
                last = Some((r, y));
            }
            let (r, y) = last.unwrap();
            match r {
                Ok(st) => {
                    let err = y
                        .iter()
                        .zip(&p.y_end)
                        .map(|(g, e)| ((g - e) / e).abs())
                        .fold(0.0, f64::max);
                    println!(
                        "{:>13} {:>7.0e} {:>12.2e} {:>10.1} {:>7} {:>5} {:>7} {:>7}",
                        method.tableau().name,
                        rtol,
                        err,
                        best * 1e6,
                        st.accepted,
                        st.rejected,
                        st.rhs_evals,
                        st.lu_factorizations
                    );
                }
                Err(e) => println!("{:>13} {:>7.0e} failed: {e}", method.tableau().name, rtol),
            }
        }
    }
}

fn main() {
    let tolerances = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10];
    table(&problems::hires(), &tolerances);
    table(&problems::van_der_pol(), &tolerances);
    table(&problems::robertson(), &tolerances);
    table(&problems::robertson_long(), &tolerances);
}
