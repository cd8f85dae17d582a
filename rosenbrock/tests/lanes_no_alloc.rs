//! `integrate_lanes` allocates its workspace once per call and nothing per step or per
//! task: a counting global allocator sees one allocation for a whole run of many tasks.
//! (Own binary with `harness = false`, so no test-harness thread allocates concurrently.)

mod lane_problem;

use lane_problem::{LaneThrows, Params, N, Q};
use rosenbrock::{Method, Options, Rosenbrock};
#[global_allocator]
static GLOBAL: testkit::alloc::Counting = testkit::alloc::Counting;

fn run<const L: usize>(method: Method, tasks: &[Params]) -> bool {
    let solver = Rosenbrock::new(method, Options::tolerances(1e-6, 1e-8));
    let mut sys = LaneThrows::<L>::new(tasks.to_vec());
    sys.record = false;
    let before = testkit::alloc::allocations();
    let report = solver.integrate_lanes::<N, Q, L, _>(&mut sys);
    let during = testkit::alloc::allocations() - before;
    let ok = during == 1 && sys.finished == tasks.len() && sys.checksum.is_finite();
    println!(
        "test {} L = {L} lane allocations ... {} ({during} allocations for {} tasks, {} lane-wide f calls)",
        method.tableau().name,
        if ok { "ok" } else { "FAILED" },
        report.tasks,
        report.rhs_calls
    );
    ok
}

fn main() {
    // The instruction-set level is chosen once per process, at its first use (reading
    // THROWSIM_ISA allocates); what is counted here is each call's own allocations.
    let _ = lanes::Isa::current();
    let tasks: Vec<Params> = (0..24)
        .map(|s| Params::random(s + 1, 0.3 + 0.2 * (s % 4) as f64))
        .collect();
    let mut failures = 0;
    for method in Method::ALL {
        failures += usize::from(!run::<1>(method, &tasks));
        failures += usize::from(!run::<4>(method, &tasks));
        failures += usize::from(!run::<8>(method, &tasks));
    }
    println!(
        "{} passed, {failures} failed",
        3 * Method::ALL.len() - failures
    );
    if failures > 0 {
        std::process::exit(1);
    }
}
