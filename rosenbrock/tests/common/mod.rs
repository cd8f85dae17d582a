//! Shared test harness: solve a problem and compare with its reference, printing t, got
//! and expected for every component when the comparison fails.
#![allow(dead_code)]

use rosenbrock::problems::Problem;
use rosenbrock::{IntegrationError, Method, Options, Rosenbrock, Stats, System};

/// Solves `p` with `method`, returning y(t_end) and the statistics.
pub fn solve<S: System + Clone>(
    method: Method,
    p: &Problem<S>,
    options: Options,
) -> Result<(Vec<f64>, Stats), IntegrationError> {
    let mut system = p.system.clone();
    let mut y = p.y0.clone();
    let solver = Rosenbrock::new(method, options);
    let stats = solver.integrate(&mut system, p.t0, &mut y, p.t_end, &[], |_, _| {})?;
    Ok((y, stats))
}

/// Largest `|got − expected| / (atol + rtol |expected|)` over the components.
pub fn scaled_error(got: &[f64], expected: &[f64], rtol: f64, atol: f64) -> f64 {
    assert_eq!(got.len(), expected.len());
    got.iter()
        .zip(expected)
        .map(|(g, e)| (g - e).abs() / (atol + rtol * e.abs()))
        .fold(0.0, f64::max)
}

/// Asserts `|got_i − expected_i| ≤ atol + rtol |expected_i|` for every component, and on
/// failure prints the whole comparison.
pub fn assert_close(label: &str, t: f64, got: &[f64], expected: &[f64], rtol: f64, atol: f64) {
    let err = scaled_error(got, expected, rtol, atol);
    if err <= 1.0 && err.is_finite() {
        return;
    }
    let mut msg = format!(
        "{label}: at t = {t} the solution is off by {err:.3} times the allowance \
         (rtol {rtol:e}, atol {atol:e})\n   i {:>24} {:>24} {:>10}\n",
        "got", "expected", "rel. err"
    );
    for (i, (g, e)) in got.iter().zip(expected).enumerate() {
        msg += &format!(
            "  {i:2} {g:24.16e} {e:24.16e} {:10.2e}\n",
            (g - e).abs() / e.abs().max(f64::MIN_POSITIVE)
        );
    }
    panic!("{msg}");
}

/// Least-squares slope of log(err) against log(h).
pub fn log_log_slope(h: &[f64], err: &[f64]) -> f64 {
    let xs: Vec<f64> = h.iter().map(|v| v.ln()).collect();
    let ys: Vec<f64> = err.iter().map(|v| v.ln()).collect();
    let n = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}
