//! Observed orders of convergence under fixed steps, of the solution and of the dense
//! output, and the dense output of adaptive solves against stepped solutions.

mod common;

use common::{assert_close, log_log_slope, scaled_error};
use rosenbrock::problems;
use rosenbrock::{Method, Options, Rosenbrock};

/// Step counts over [0, 3]: coarse enough that the error stays far above roundoff for
/// the order-5 method, fine enough to be in the asymptotic regime for all.
fn step_counts(method: Method) -> [usize; 4] {
    match method {
        Method::Rodas5P => [8, 16, 32, 64],
        _ => [16, 32, 64, 128],
    }
}

/// Max-norm error at t_end and over dense samples at θ = 0.25, 0.5, 0.8 of every step, on
/// the smooth non-autonomous problem (λ = −1), with `steps` fixed steps.
fn fixed_step_errors(method: Method, steps: usize) -> (f64, f64) {
    let p = problems::nonautonomous(-1.0);
    let h = (p.t_end - p.t0) / steps as f64;
    let samples: Vec<f64> = (0..steps)
        .flat_map(|k| [0.25, 0.5, 0.8].map(|th| p.t0 + (k as f64 + th) * h))
        .collect();
    let mut sys = p.system.clone();
    let mut y = p.y0.clone();
    let mut dense_err: f64 = 0.0;
    let solver = Rosenbrock::new(method, Options::fixed(h));
    let stats = solver
        .integrate(&mut sys, p.t0, &mut y, p.t_end, &samples, |t, yt| {
            let exact = p.system.exact(t);
            for (a, b) in yt.iter().zip(&exact) {
                dense_err = dense_err.max((a - b).abs());
            }
        })
        .unwrap();
    assert_eq!(
        stats.accepted, steps,
        "fixed mode takes exactly the steps asked for"
    );
    assert_eq!(stats.rejected, 0);
    let end_err = y
        .iter()
        .zip(&p.y_end)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    (end_err, dense_err)
}

#[test]
fn fixed_step_solution_converges_at_the_method_order() {
    for method in Method::ALL {
        let counts = step_counts(method);
        let h: Vec<f64> = counts.iter().map(|&n| 3.0 / n as f64).collect();
        let err: Vec<f64> = counts
            .iter()
            .map(|&n| fixed_step_errors(method, n).0)
            .collect();
        let slope = log_log_slope(&h, &err);
        let p = f64::from(method.tableau().order);
        eprintln!(
            "{}: solution order {slope:.2} (expected {p})",
            method.tableau().name
        );
        assert!(
            (slope - p).abs() < 0.3,
            "{}: observed order {slope:.2}, expected {p}; h = {h:?}, errors = {err:?}",
            method.tableau().name
        );
    }
}

#[test]
fn fixed_step_dense_output_converges_at_its_order() {
    // Global dense error = global error of the steps (order p) + local interpolation
    // error (order q + 1 for a continuous extension of order q).
    for method in Method::ALL {
        let tab = method.tableau();
        let counts = step_counts(method);
        let h: Vec<f64> = counts.iter().map(|&n| 3.0 / n as f64).collect();
        let err: Vec<f64> = counts
            .iter()
            .map(|&n| fixed_step_errors(method, n).1)
            .collect();
        let slope = log_log_slope(&h, &err);
        let expected = f64::from(tab.order.min(tab.dense_order + 1));
        eprintln!(
            "{}: dense output order {slope:.2} (expected {expected})",
            tab.name
        );
        assert!(
            (slope - expected).abs() < 0.3,
            "{}: dense output order {slope:.2}, expected {expected}; errors = {err:?}",
            tab.name
        );
    }
}

#[test]
fn fixed_step_mode_lands_on_the_end_and_breakpoints() {
    // 0.37 and 1 − 0.37 are not multiples of h = 0.1: each piece gets ceil(len/h) equal
    // steps, and the state at the breakpoint is still the exact-time one.
    let p = problems::switched();
    let mut sys = p.system.clone();
    let mut y = p.y0.clone();
    let stats = Rosenbrock::new(Method::Rodas4, Options::fixed(0.1))
        .integrate(&mut sys, p.t0, &mut y, p.t_end, &[], |_, _| {})
        .unwrap();
    assert_eq!(stats.accepted, 4 + 7);
    assert_eq!(sys.entered, vec![0.0, 0.37]);
}

/// Every 1 ms of [0, 3] on the stiff non-autonomous problem: the dense output is within a
/// small multiple of the tolerance, and sampling does not change the steps.
///
/// The multiple is 100 because Rodas4's interpolant, like its steps, suffers order
/// reduction on this Prothero–Robinson problem (the defect Steinebach's Rodas4P/Rodas5P
/// were built to remove): it reaches ~70 tolerances early on, where the others stay
/// below 10. A wrong interpolant is off by many orders of magnitude more.
#[test]
fn adaptive_dense_output_every_millisecond_matches_the_exact_solution() {
    let p = problems::nonautonomous(-1e4);
    let samples: Vec<f64> = (0..=3000).map(|k| f64::from(k) * 1e-3).collect();
    for method in Method::ALL {
        let rtol = if method.tableau().order >= 4 {
            1e-8
        } else {
            1e-5
        };
        let atol = rtol * 1e-2;
        let solver = Rosenbrock::new(method, Options::tolerances(rtol, atol));
        let mut sys = p.system.clone();
        let mut y = p.y0.clone();
        let mut seen = Vec::new();
        let mut worst = (0.0, 0.0);
        let sampled = solver
            .integrate(&mut sys, p.t0, &mut y, p.t_end, &samples, |t, yt| {
                seen.push(t);
                let e = scaled_error(yt, &p.system.exact(t), rtol, atol);
                if e > worst.0 {
                    worst = (e, t);
                }
            })
            .unwrap();
        assert_eq!(seen, samples, "every sample once, in order");
        let (e, t) = worst;
        assert!(
            e < 100.0,
            "{}: dense output {e:.1} tolerances off at t = {t}",
            method.tableau().name
        );
        let mut y2 = p.y0.clone();
        let unsampled = solver
            .integrate(&mut sys, p.t0, &mut y2, p.t_end, &[], |_, _| {})
            .unwrap();
        assert_eq!(
            sampled.accepted, unsampled.accepted,
            "samples must not shorten steps"
        );
        assert_eq!(sampled.rejected, unsampled.rejected);
        assert_eq!(y, y2);
    }
}

#[test]
fn adaptive_dense_output_matches_solves_that_stop_at_the_sample() {
    // HIRES, sampled at a few times; each sample is compared with a solve from t0 that
    // steps onto that time as its end point.
    let p = problems::hires();
    let samples = [0.7, 5.0, 12.3, 150.0, 321.0];
    // Not ROS3P: HIRES's first four equations are linear, where ROS3P's error estimate
    // is blind (see robustness.rs), so its two solves differ by far more than rtol.
    for method in [Method::Rodas5P, Method::Rodas4, Method::Rosenbrock23] {
        let rtol = if method.tableau().order >= 4 {
            1e-8
        } else {
            1e-5
        };
        let atol = 1e-12;
        let solver = Rosenbrock::new(method, Options::tolerances(rtol, atol));
        let mut dense = Vec::new();
        let mut y = p.y0.clone();
        let mut sys = p.system.clone();
        solver
            .integrate(&mut sys, p.t0, &mut y, p.t_end, &samples, |_, yt| {
                dense.push(yt.to_vec())
            })
            .unwrap();
        for (&ts, yd) in samples.iter().zip(&dense) {
            let mut ys = p.y0.clone();
            solver
                .integrate(&mut sys, p.t0, &mut ys, ts, &[], |_, _| {})
                .unwrap();
            assert_close(
                &format!("{} dense vs stepped", method.tableau().name),
                ts,
                yd,
                &ys,
                20.0 * rtol,
                20.0 * atol,
            );
        }
    }
}
