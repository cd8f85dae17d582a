//! The step-size controller under fragile error estimates: estimates that vanish,
//! Jacobians that are wrong, estimates dominated by roundoff.

mod common;

use common::{assert_close, solve};
use rosenbrock::problems;
use rosenbrock::{ErrorKind, Method, Options, Rosenbrock, System};

/// y₁' = 1, y₂' = 2t: every method integrates this exactly (solution of degree 2) and so
/// does every embedded formula, so the error estimate is pure roundoff.
#[derive(Clone)]
struct Quadratic;

impl System for Quadratic {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, _y: &[f64], dy: &mut [f64]) {
        dy[0] = 1.0;
        dy[1] = 2.0 * t;
    }
    fn jacobian(&self, _t: f64, _y: &[f64], _jac: &mut [f64]) {}
    fn time_derivative(&self, _t: f64, _y: &[f64], _fy: &[f64], dfdt: &mut [f64]) {
        dfdt[0] = 0.0;
        dfdt[1] = 2.0;
    }
}

#[test]
fn a_vanishing_error_estimate_grows_the_step_by_at_most_fac_max() {
    let t_end = 1e6;
    for method in Method::ALL {
        let name = method.tableau().name;
        let solver = Rosenbrock::new(method, Options::tolerances(1e-8, 1e-10));
        let mut y = vec![0.0, 0.0];
        let st = solver
            .integrate(&mut Quadratic, 0.0, &mut y, t_end, &[], |_, _| {})
            .unwrap();
        assert_close(name, t_end, &y, &[t_end, t_end * t_end], 1e-12, 1e-12);
        // From the starting step (≥ 1e-6) to 1e6 at ×6 per step is at most 24 steps; a
        // controller dividing by a zero error would blow up or stall instead.
        assert!(st.accepted <= 24 && st.rejected == 0, "{name}: {st:?}");
        // h_max caps the growth.
        let capped = Rosenbrock::new(
            method,
            Options {
                h_max: 1e4,
                ..Options::tolerances(1e-8, 1e-10)
            },
        );
        let mut y = vec![0.0, 0.0];
        let st = capped
            .integrate(&mut Quadratic, 0.0, &mut y, t_end, &[], |_, _| {})
            .unwrap();
        assert!(
            st.max_step <= 1e4 && (100..=115).contains(&st.accepted),
            "{name}: {st:?}"
        );
    }
}

#[test]
fn ros3p_is_blind_on_linear_problems_unless_the_step_is_capped() {
    // ROS3P's embedded formula has the same stability function as the method (see
    // tableaus.rs), so on y' = Ay its estimate is zero: the steps grow by fac_max every
    // step and the answer is wrong by percents, whatever the tolerance. This pins the
    // known defect of the published pair (also reported against OrdinaryDiffEq.jl);
    // capping h restores accuracy. Rosenbrock23 has no such blind spot.
    let p = problems::linear_stiff();
    let (y, st) = solve(Method::Ros3p, &p, Options::tolerances(1e-8, 1e-12)).unwrap();
    let rel = ((y[0] - p.y_end[0]) / p.y_end[0]).abs();
    assert!(st.accepted < 15 && rel > 1e-3, "{st:?}, rel. error {rel:e}");
    let capped = Options {
        h_max: 1e-3,
        ..Options::tolerances(1e-8, 1e-12)
    };
    let (y, _) = solve(Method::Ros3p, &p, capped).unwrap();
    assert_close("ROS3P, h ≤ 1e-3", p.t_end, &y, &p.y_end, 1e-7, 1e-10);
    let (y, _) = solve(Method::Rosenbrock23, &p, Options::tolerances(1e-8, 1e-12)).unwrap();
    // (Order 2: its global error is a few hundred times rtol at this tolerance.)
    assert_close("Rosenbrock23", p.t_end, &y, &p.y_end, 1e-5, 1e-9);
}

/// HIRES with a Jacobian that is wrong by a factor `scale`.
#[derive(Clone)]
struct WrongJacobian {
    scale: f64,
}

impl System for WrongJacobian {
    fn dim(&self) -> usize {
        8
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        problems::Hires.rhs(t, y, dy)
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) {
        problems::Hires.jacobian(t, y, jac);
        jac.iter_mut().for_each(|v| *v *= self.scale);
    }
    fn is_autonomous(&self) -> bool {
        true
    }
}

#[test]
fn an_inexact_jacobian_costs_steps_but_does_not_collapse_the_step_size() {
    let p = problems::hires();
    let rtol = 1e-6;
    let options = || Options::tolerances(rtol, 1e-10);
    for method in Method::ALL {
        let name = method.tableau().name;
        let (_, exact_j) = solve(method, &p, options()).unwrap();
        for scale in [0.5, 0.0] {
            let mut sys = WrongJacobian { scale };
            let mut y = p.y0.clone();
            let st = Rosenbrock::new(method, options())
                .integrate(&mut sys, p.t0, &mut y, p.t_end, &[], |_, _| {})
                .unwrap_or_else(|e| panic!("{name}, J × {scale}: {e}"));
            // The controller shortens the steps to what the wrong J can stabilise, but
            // keeps them within two decades of the exact-J run's shortest step…
            assert!(
                st.min_step > 0.01 * exact_j.min_step,
                "{name}, J × {scale}: min step {:e} vs {:e}",
                st.min_step,
                exact_j.min_step
            );
            // …and does not drown in rejections or steps.
            assert!(
                st.accepted < 200 * exact_j.accepted,
                "{name}, J × {scale}: {st:?}"
            );
            assert!(st.rejected < st.accepted, "{name}, J × {scale}: {st:?}");
            // Accuracy degrades (order reduction) but stays bounded; Rosenbrock23 is a
            // W-method, whose order does not depend on J, and stays near the tolerance.
            let k = if method == Method::Rosenbrock23 {
                20.0
            } else {
                2000.0
            };
            for (i, (got, want)) in y.iter().zip(&p.y_end).enumerate() {
                assert!(
                    (got - want).abs() <= k * rtol * want.abs(),
                    "{name}, J × {scale}, y[{i}]: {got:e} vs {want:e}"
                );
            }
        }
    }
}

/// HIRES plus a ninth component `y₉' = g(y)`, asked to be held to an absolute tolerance
/// of 1e-300 — far below anything its error estimate can reach. `noise` makes g pure
/// roundoff, `(a + b) − a − b` ≈ 1e-17 or 0, so the estimate jumps between 0 and 1e283
/// with no relation to h; otherwise g = y₁² is smooth and its error estimate is a
/// truncation error that no representable step brings below 1e-300.
#[derive(Clone)]
struct Unattainable {
    noise: bool,
}

impl System for Unattainable {
    fn dim(&self) -> usize {
        9
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        problems::Hires.rhs(t, &y[..8], &mut dy[..8]);
        dy[8] = if self.noise {
            let (a, b) = (0.1 + y[0] * 1e-3, 0.2);
            (a + b) - a - b
        } else {
            y[0] * y[0]
        };
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) {
        let mut j8 = [0.0; 64];
        problems::Hires.jacobian(t, &y[..8], &mut j8);
        for c in 0..8 {
            jac[9 * c..9 * c + 8].copy_from_slice(&j8[8 * c..8 * c + 8]);
        }
        if !self.noise {
            jac[8] = 2.0 * y[0];
        }
    }
    fn is_autonomous(&self) -> bool {
        true
    }
}

fn unattainable(method: Method, noise: bool) -> (rosenbrock::IntegrationError, Vec<f64>) {
    let p = problems::hires();
    let mut atol = vec![1e-10; 9];
    atol[8] = 1e-300;
    let mut rtol = vec![1e-6; 9];
    rtol[8] = 0.0;
    let solver = Rosenbrock::new(
        method,
        Options {
            rtol: rtol.into(),
            atol: atol.into(),
            max_steps: 5000,
            ..Options::default()
        },
    );
    let mut y = p.y0.clone();
    y.push(0.0);
    let err = solver
        .integrate(
            &mut Unattainable { noise },
            p.t0,
            &mut y,
            p.t_end,
            &[],
            |_, _| {},
        )
        .expect_err(method.tableau().name);
    (err, y)
}

#[test]
fn an_unattainable_tolerance_fails_fast_and_cleanly() {
    for method in Method::ALL {
        let name = method.tableau().name;
        let (err, y) = unattainable(method, false);
        assert!(
            matches!(err.kind, ErrorKind::StepSizeTooSmall { .. }),
            "{name}: {err}"
        );
        // Each rejection cuts h by 5; the solver gives up after a few dozen in a row
        // instead of crawling on to max_steps.
        assert!(err.stats.steps() < 100, "{name}: {:?}", err.stats);
        assert!(
            err.t < 1e-20 && y.iter().all(|v| v.is_finite()),
            "{name}: {err}"
        );
        assert!(err.to_string().contains(&format!("t = {}", err.t)), "{err}");
    }
}

#[test]
fn an_estimate_of_pure_roundoff_ends_in_a_clean_error() {
    // The estimate is 0 or 1e283 at random: occasional acceptances keep resetting the
    // rejection count, and a rejection forbids growth on the next step, so h can only
    // shrink. The solve must still end in an error value with the time it reached.
    for method in Method::ALL {
        let name = method.tableau().name;
        let (err, y) = unattainable(method, true);
        assert!(
            matches!(
                err.kind,
                ErrorKind::StepSizeTooSmall { .. } | ErrorKind::TooManySteps { .. }
            ),
            "{name}: {err}"
        );
        assert!(
            err.t < 321.0 && y.iter().all(|v| v.is_finite()),
            "{name}: {err}"
        );
        assert!(err.to_string().contains(&format!("t = {}", err.t)), "{err}");
    }
}

#[test]
fn a_forced_step_size_floor_fails_with_the_time_it_was_reached() {
    // HIRES needs steps of ~1e-4 near t = 0: a floor of 0.5 cannot be met.
    let p = problems::hires();
    let solver = Rosenbrock::new(
        Method::Rodas5P,
        Options {
            h_min: 0.5,
            ..Options::tolerances(1e-6, 1e-10)
        },
    );
    let mut y = p.y0.clone();
    let err = solver
        .integrate(&mut p.system.clone(), p.t0, &mut y, p.t_end, &[], |_, _| {})
        .unwrap_err();
    let ErrorKind::StepSizeTooSmall { h } = err.kind else {
        panic!("{err}")
    };
    assert!(h < 0.5 && err.t < p.t_end, "{err}");
    assert!(err.to_string().starts_with("step size"), "{err}");
}
