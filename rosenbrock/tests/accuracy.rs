//! Every method solves every reference problem to within a tolerance-appropriate distance
//! of its exact or published solution.
//!
//! The global error of a stiff problem may exceed the local tolerance by the problem's
//! error propagation; the allowances below (`K · (rtol |ref| + atol)`) leave room for
//! that and nothing like the orders of magnitude a wrong coefficient costs.

mod common;

use common::{assert_close, solve};
use rosenbrock::problems::{self, Problem};
use rosenbrock::{Method, Options, Rosenbrock, System, Tolerance};

/// Tight tolerance for the high-order methods, loose for the low-order ones.
fn rtol_for(method: Method) -> f64 {
    match method {
        Method::Rodas5P | Method::Rodas4 => 1e-8,
        Method::Ros3p | Method::Rosenbrock23 => 1e-5,
    }
}

/// Solves with `rtol_for(method)` and `atol` (absolute tolerance of the solve, also the
/// absolute allowance of the check), and checks within `k` times the tolerance.
fn check<S: System + Clone>(p: &Problem<S>, atol: Tolerance, k: f64) {
    check_methods(&Method::ALL, p, atol, k)
}

fn check_methods<S: System + Clone>(methods: &[Method], p: &Problem<S>, atol: Tolerance, k: f64) {
    for &method in methods {
        let rtol = rtol_for(method);
        let options = Options {
            atol: atol.clone(),
            ..Options::tolerances(rtol, 1.0)
        };
        let (y, stats) = solve(method, p, options).unwrap_or_else(|e| {
            panic!("{} on {}: {e}", method.tableau().name, p.name);
        });
        let label = format!(
            "{} on {} ({} steps)",
            method.tableau().name,
            p.name,
            stats.accepted
        );
        // Per-component check with each component's own absolute tolerance.
        for i in 0..y.len() {
            assert_close(
                &format!("{label}, component {i}"),
                p.t_end,
                &y[i..=i],
                &p.y_end[i..=i],
                k * rtol,
                k * atol.at(i),
            );
        }
    }
}

#[test]
fn linear_stiff_system_with_exact_solution() {
    // Not ROS3P: its embedded formula has the same stability function as the method, so
    // on linear constant-coefficient problems its error estimate vanishes identically
    // and the step size is not controlled (see robustness.rs, which pins this down).
    let methods = [Method::Rodas5P, Method::Rodas4, Method::Rosenbrock23];
    // Rosenbrock23 (order 2) accumulates 25x its tolerance over the slow mode.
    check_methods(&methods, &problems::linear_stiff(), 1e-10.into(), 50.0);
}

#[test]
fn non_autonomous_stiff_problem_exercises_the_time_derivative() {
    // Prothero–Robinson with λ = −10⁴: the stages' ∂f/∂t terms carry the forcing.
    check(&problems::nonautonomous(-1e4), 1e-10.into(), 20.0);
}

#[test]
fn robertson_to_t_40() {
    check(
        &problems::robertson(),
        Tolerance::PerComponent(vec![1e-10, 1e-14, 1e-10]),
        20.0,
    );
}

#[test]
fn robertson_to_t_1e11() {
    // y₂ decays to 8e-14: its absolute tolerance must be far below that.
    check(
        &problems::robertson_long(),
        Tolerance::PerComponent(vec![1e-14, 1e-20, 1e-14]),
        50.0,
    );
}

#[test]
fn van_der_pol_mu_1000() {
    // Two relaxation jumps amplify the local errors; hence the larger allowance.
    check(&problems::van_der_pol(), 1e-10.into(), 50.0);
}

#[test]
fn hires() {
    check(&problems::hires(), 1e-12.into(), 20.0);
}

#[test]
fn stack_and_heap_storage_compute_the_same_solution() {
    let p = problems::hires();
    for method in Method::ALL {
        let solver = Rosenbrock::new(method, Options::tolerances(1e-7, 1e-11));
        let mut heap_y = p.y0.clone();
        let mut sys = p.system.clone();
        let heap = solver
            .integrate(&mut sys, p.t0, &mut heap_y, p.t_end, &[], |_, _| {})
            .unwrap();
        let mut stack_y: [f64; 8] = p.y0.clone().try_into().unwrap();
        let stack = solver
            .integrate_sized(&mut sys, p.t0, &mut stack_y, p.t_end, &[], |_, _| {})
            .unwrap();
        assert_eq!(heap, stack, "{}: same work", method.tableau().name);
        assert_close(
            &format!("{} stack vs heap", method.tableau().name),
            p.t_end,
            &stack_y,
            &heap_y,
            1e-13,
            1e-18,
        );
    }
}
