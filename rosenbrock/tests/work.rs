//! Work counters: exact bookkeeping identities, and loose pins (±25 %) of the step counts
//! on HIRES, so that a regression in efficiency shows up as a failing test.

mod common;

use common::solve;
use rosenbrock::problems;
use rosenbrock::{Method, Options, Stats};

/// Checks the identities every adaptive solve of a single-piece problem without singular
/// matrices must satisfy.
fn check_identities(method: Method, st: &Stats, autonomous: bool) {
    let tab = method.tableau();
    let name = tab.name;
    let steps = st.steps();
    // One LU per attempt, one back-substitution per stage and attempt.
    assert_eq!(st.lu_factorizations, steps, "{name}: LUs");
    assert_eq!(st.linear_solves, tab.stages * steps, "{name}: solves");
    // One Jacobian per point a step starts from: a rejected step's retry reuses it.
    assert_eq!(st.jacobian_evals, st.accepted, "{name}: Jacobians");
    let dfdt = if autonomous { 0 } else { st.jacobian_evals };
    assert_eq!(st.time_derivative_evals, dfdt, "{name}: df/dt");
    // f: the starting-step heuristic (1), f(t, y) at each step start, and the new stage
    // points of every attempt (ROS3P's stage 3 reuses stage 2's point; Rosenbrock23's
    // stage 3 is the next step's start).
    let expected_f = match method {
        Method::Rodas5P | Method::Rodas4 => 1 + st.accepted + (tab.stages - 1) * steps,
        Method::Ros3p => 1 + st.accepted + steps,
        Method::Rosenbrock23 => 1 + 1 + 2 * steps,
    };
    assert_eq!(st.rhs_evals, expected_f, "{name}: f evaluations");
}

#[test]
fn counters_obey_the_bookkeeping_identities() {
    for method in Method::ALL {
        let (_, st) = solve(method, &problems::hires(), Options::tolerances(1e-6, 1e-10)).unwrap();
        check_identities(method, &st, true);
        assert!(
            st.rejected > 0 || method == Method::Rosenbrock23,
            "rejections exercised"
        );
        let (_, st) = solve(
            method,
            &problems::nonautonomous(-1e4),
            Options::tolerances(1e-6, 1e-10),
        )
        .unwrap();
        check_identities(method, &st, false);
    }
}

/// Accepted steps on HIRES (atol = 1e-4 rtol) measured when the controller was written;
/// a change of more than 25 % either way is a change in the method's efficiency that
/// must be explained (and these pins updated).
const HIRES_STEPS: [(Method, f64, usize); 8] = [
    (Method::Rodas5P, 1e-6, 210),
    (Method::Rodas4, 1e-6, 366),
    (Method::Ros3p, 1e-6, 1814),
    (Method::Rosenbrock23, 1e-6, 1928),
    (Method::Rodas5P, 1e-8, 784),
    (Method::Rodas4, 1e-8, 2100),
    (Method::Ros3p, 1e-8, 11610),
    (Method::Rosenbrock23, 1e-8, 11145),
];

#[test]
fn hires_work_is_pinned() {
    for (method, rtol, pinned) in HIRES_STEPS {
        let (_, st) = solve(
            method,
            &problems::hires(),
            Options::tolerances(rtol, rtol * 1e-4),
        )
        .unwrap();
        let (lo, hi) = (pinned as f64 * 0.75, pinned as f64 * 1.25);
        let got = st.accepted as f64;
        assert!(
            (lo..=hi).contains(&got),
            "{} on HIRES at rtol {rtol:e}: {} accepted steps, pinned {pinned} ± 25 % ({st:?})",
            method.tableau().name,
            st.accepted
        );
        // Rejections stay a small fraction on this smooth problem.
        assert!(
            st.rejected * 20 <= st.accepted,
            "{}: {st:?}",
            method.tableau().name
        );
    }
}

#[test]
fn higher_order_pays_off_at_tight_tolerance() {
    // At rtol 1e-10 Rodas5P must need fewer f evaluations than Rodas4, and both far
    // fewer than the low-order methods at 1e-8.
    let opts = |rtol: f64| Options::tolerances(rtol, rtol * 1e-4);
    let f = |m, rtol| {
        solve(m, &problems::hires(), opts(rtol))
            .unwrap()
            .1
            .rhs_evals
    };
    assert!(f(Method::Rodas5P, 1e-10) < f(Method::Rodas4, 1e-10));
    assert!(f(Method::Rodas4, 1e-8) < f(Method::Rosenbrock23, 1e-8));
}
