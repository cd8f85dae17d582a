//! Failures are error values naming the time and the reason, never panics.

use rosenbrock::problems;
use rosenbrock::{ErrorKind, IntegrationError, Method, Options, Rosenbrock, System};

#[test]
fn a_solution_that_blows_up_returns_an_error_near_the_singularity() {
    // y' = y², y(0) = 1: y = 1/(1 − t) is infinite at t = 1.
    let p = problems::blow_up();
    for method in Method::ALL {
        let name = method.tableau().name;
        let mut y = p.y0.clone();
        let err = Rosenbrock::new(method, Options::tolerances(1e-6, 1e-8))
            .integrate(&mut p.system.clone(), p.t0, &mut y, p.t_end, &[], |_, _| {})
            .expect_err(name);
        assert!(
            matches!(
                err.kind,
                ErrorKind::StepSizeTooSmall { .. } | ErrorKind::NonFiniteState { .. }
            ),
            "{name}: {err}"
        );
        // A linearly implicit step can jump across a pole (the rational stability
        // function has no singularity there), so the failure may come just after t = 1.
        assert!(
            (err.t - 1.0).abs() < 1e-3,
            "{name}: stopped at t = {}",
            err.t
        );
        // The state left behind is the last accepted one: finite, and far up the
        // branch (so close to the pole it cannot be compared with 1/(1 − t), whose
        // sensitivity to the pole's position is unbounded).
        assert!(y[0].is_finite() && y[0] > 1e3, "{name}: y = {}", y[0]);
        let msg = err.to_string();
        assert!(msg.contains(&format!("t = {}", err.t)), "{msg}");
        // It is a std::error::Error.
        let boxed: Box<dyn std::error::Error> = Box::new(err);
        assert!(!boxed.to_string().is_empty());
    }
}

#[test]
fn exceeding_max_steps_is_an_error_with_the_time_reached() {
    let p = problems::hires();
    let mut y = p.y0.clone();
    let err = Rosenbrock::new(
        Method::Rodas5P,
        Options {
            max_steps: 10,
            ..Options::tolerances(1e-6, 1e-10)
        },
    )
    .integrate(&mut p.system.clone(), p.t0, &mut y, p.t_end, &[], |_, _| {})
    .unwrap_err();
    assert_eq!(err.kind, ErrorKind::TooManySteps { max_steps: 10 });
    assert_eq!(err.stats.steps(), 10);
    assert!(err.t > p.t0 && err.t < p.t_end);
    assert!(err.to_string().contains("more than 10 steps"), "{err}");
}

/// A 1-D system whose Jacobian is `shift` exactly, making W = shift − J = 0 for the step
/// whose 1/(hγ) equals `shift`.
struct SingularAt {
    shift: f64,
}

impl System for SingularAt {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = self.shift * y[0];
    }
    fn jacobian(&self, _t: f64, _y: &[f64], jac: &mut [f64]) {
        jac[0] = self.shift;
    }
    fn is_autonomous(&self) -> bool {
        true
    }
}

#[test]
fn a_singular_iteration_matrix_is_an_error_in_fixed_step_mode() {
    let h = 0.125; // 1/(hγ) is exact in binary for γ = 1/4 (Rodas4)
    let tab = Method::Rodas4.tableau();
    let mut sys = SingularAt {
        shift: 1.0 / (h * tab.gamma),
    };
    let mut y = vec![1.0];
    let err = Rosenbrock::new(Method::Rodas4, Options::fixed(h))
        .integrate(&mut sys, 0.0, &mut y, 1.0, &[], |_, _| {})
        .unwrap_err();
    assert_eq!(err.kind, ErrorKind::SingularMatrix { h });
    assert_eq!(err.t, 0.0);
    assert!(err.to_string().contains("singular at t = 0"), "{err}");
}

#[test]
fn adaptive_mode_steps_around_a_singular_matrix() {
    // The same system in adaptive mode with h0 on the singular step: the step is halved
    // and the solve goes on (y' = 32 y grows fast; stop early).
    let tab = Method::Rodas4.tableau();
    let h = 0.125;
    let mut sys = SingularAt {
        shift: 1.0 / (h * tab.gamma),
    };
    let mut y = vec![1.0];
    let st = Rosenbrock::new(
        Method::Rodas4,
        Options {
            h0: Some(h),
            ..Options::tolerances(1e-6, 1e-8)
        },
    )
    .integrate(&mut sys, 0.0, &mut y, 0.25, &[], |_, _| {})
    .unwrap();
    assert!(st.rejected >= 1);
    let exact = (sys.shift * 0.25).exp();
    assert!(((y[0] - exact) / exact).abs() < 1e-4, "{} vs {exact}", y[0]);
}

/// f becomes NaN from t = 0.5 on.
struct NanAfterHalf;

impl System for NanAfterHalf {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = if t >= 0.5 { f64::NAN } else { -y[0] };
    }
    fn jacobian(&self, _t: f64, _y: &[f64], jac: &mut [f64]) {
        jac[0] = -1.0;
    }
}

#[test]
fn a_system_that_returns_nan_is_an_error_at_that_time() {
    let mut y = vec![1.0];
    let err = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-6, 1e-8))
        .integrate(&mut NanAfterHalf, 0.0, &mut y, 1.0, &[], |_, _| {})
        .unwrap_err();
    assert!(
        matches!(err.kind, ErrorKind::NonFiniteState { .. }),
        "{err}"
    );
    assert!(err.t > 0.49 && err.t <= 0.5, "{err}");
    assert!(((y[0] - (-err.t).exp()) / y[0]).abs() < 1e-5);
}

#[test]
fn invalid_arguments_are_errors() {
    let p = problems::hires();
    let solver = Rosenbrock::new(Method::Rodas4, Options::default());
    let run = |solver: &Rosenbrock, y: &mut Vec<f64>, t_end: f64, samples: &[f64]| {
        solver.integrate(&mut p.system.clone(), 0.0, y, t_end, samples, |_, _| {})
    };
    let invalid = |r: Result<_, IntegrationError>| {
        matches!(
            r,
            Err(IntegrationError {
                kind: ErrorKind::InvalidInput { .. },
                ..
            })
        )
    };
    assert!(
        invalid(run(&solver, &mut p.y0.clone(), -1.0, &[])),
        "backwards"
    );
    assert!(
        invalid(run(&solver, &mut vec![1.0; 3], 1.0, &[])),
        "wrong length"
    );
    assert!(
        invalid(run(&solver, &mut p.y0.clone(), 1.0, &[0.5, 0.1])),
        "unsorted"
    );
    let bad_atol = Rosenbrock::new(Method::Rodas4, Options::tolerances(1e-6, 0.0));
    assert!(
        invalid(run(&bad_atol, &mut p.y0.clone(), 1.0, &[])),
        "atol = 0"
    );
    let short = Rosenbrock::new(
        Method::Rodas4,
        Options {
            atol: vec![1e-8; 3].into(),
            ..Options::default()
        },
    );
    assert!(
        invalid(run(&short, &mut p.y0.clone(), 1.0, &[])),
        "atol length"
    );
    // The stack path checks the dimension too.
    let mut y3 = [1.0, 0.0, 0.0];
    let r = solver.integrate_sized(&mut p.system.clone(), 0.0, &mut y3, 1.0, &[], |_, _| {});
    assert!(invalid(r), "stack dimension");
    // t0 == t_end is no error: only t0 is entered and sampled.
    let mut seen = 0;
    let st = solver
        .integrate(
            &mut p.system.clone(),
            0.0,
            &mut p.y0.clone(),
            0.0,
            &[0.0, 1.0],
            |_, _| seen += 1,
        )
        .unwrap();
    assert_eq!((seen, st.accepted), (1, 0));
}
