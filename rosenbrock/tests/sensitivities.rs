//! Forward sensitivities (`Rosenbrock::integrate_sensitivities`) against known
//! sensitivities: a linear system's closed form, a moving switch with a state reset, and
//! Robertson's rate constants against central differences of whole solves; with the steps
//! of the values alone, the value part and the work are the plain solve's, bit for bit.

// Index loops over parameters and components read like the formulas.
#![allow(clippy::needless_range_loop)]

mod common;

use lanes::Dual;
use rosenbrock::linalg::Heap;
use rosenbrock::problems::{self, LinearStiff};
use rosenbrock::{Method, Options, Rosenbrock, Sensitivities, SensitivityControl, Stats, System};

use SensitivityControl::{Included, ValuesOnly};

/// y(t_end) with its derivatives, from y₀ with zero derivatives.
fn solve_with_sensitivities<S, const N: usize, const P: usize>(
    control: SensitivityControl<P>,
    solver: &Rosenbrock,
    system: &S,
    t0: f64,
    y0: &[f64],
    t_end: f64,
) -> ([Dual<P>; N], Stats)
where
    S: Sensitivities<N, P> + Clone,
{
    let mut system = system.clone();
    let mut y: [Dual<P>; N] = std::array::from_fn(|k| Dual::constant(y0[k]));
    let stats = solver
        .integrate_sensitivities::<Heap, _, _, N, P>(
            control,
            &mut system,
            t0,
            &mut y,
            t_end,
            &[],
            |_, _| {},
        )
        .expect("the differentiated solve succeeds");
    (y, stats)
}

fn plain<S: System + Clone>(
    solver: &Rosenbrock,
    system: &S,
    t0: f64,
    y0: &[f64],
    t_end: f64,
) -> (Vec<f64>, Stats) {
    let mut system = system.clone();
    let mut y = y0.to_vec();
    let stats = solver
        .integrate_with::<Heap, _, _>(&mut system, t0, &mut y, t_end, &[], |_, _| {})
        .expect("the plain solve succeeds");
    (y, stats)
}

/// Column `k` of the sensitivities: `∂y_i/∂p_k` for every i.
fn column<const N: usize, const P: usize>(y: &[Dual<P>; N], k: usize) -> Vec<f64> {
    y.iter().map(|d| d.eps[k]).collect()
}

#[test]
fn linear_system_sensitivities_to_its_eigenvalues_match_the_closed_form() {
    let p = problems::linear_stiff();
    let want = p.system.exact_sensitivity(&p.y0, p.t_end);
    // Not ROS3P: its error estimate is blind on linear problems (`Method::Ros3p`), and the
    // derivatives obey a linear equation too, so it takes steps that the values survive
    // and their derivatives do not (7 % off), whether they are in the error norm or not.
    let cases = [
        (Method::Rodas5P, ValuesOnly, 1e-6),
        (Method::Rodas4, ValuesOnly, 1e-6),
        (Method::Rosenbrock23, ValuesOnly, 1e-5),
        (
            Method::Rodas5P,
            Included {
                parameter_scale: [1.0; 3],
            },
            1e-7,
        ),
        (
            Method::Rosenbrock23,
            Included {
                parameter_scale: [1.0; 3],
            },
            1e-6,
        ),
    ];
    for (method, control, rtol) in cases {
        let solver = Rosenbrock::new(method, Options::tolerances(1e-10, 1e-12));
        let (y, _) = solve_with_sensitivities(control, &solver, &p.system, p.t0, &p.y0, p.t_end);
        for k in 0..3 {
            let want_k: Vec<f64> = (0..3).map(|i| want[i][k]).collect();
            // ∂y/∂λ₁ ≈ 0.27 at t = 2; the stiff eigenvalues' sensitivities are e^{−2000}
            // and below, so an absolute allowance too.
            common::assert_close(
                &format!("{method:?} {control:?} ∂y/∂λ{}", k + 1),
                p.t_end,
                &column(&y, k),
                &want_k,
                rtol,
                1e-9,
            );
        }
    }
}

#[test]
fn with_the_values_steps_the_value_part_and_the_work_are_the_plain_solves_bit_for_bit() {
    let rob = problems::robertson();
    let lin = problems::linear_stiff();
    for method in [Method::Rodas5P, Method::Rosenbrock23] {
        let solver = Rosenbrock::new(method, Options::tolerances(1e-6, 1e-10));
        let (y, stats) =
            solve_with_sensitivities(ValuesOnly, &solver, &rob.system, rob.t0, &rob.y0, rob.t_end);
        let (want, want_stats) = plain(&solver, &rob.system, rob.t0, &rob.y0, rob.t_end);
        let got: Vec<u64> = y.iter().map(|d| d.re.to_bits()).collect();
        let want: Vec<u64> = want.iter().map(|x| x.to_bits()).collect();
        assert_eq!(got, want, "{method:?} Robertson");
        assert_eq!(stats, want_stats, "{method:?} Robertson");
        let (y, stats) =
            solve_with_sensitivities(ValuesOnly, &solver, &lin.system, lin.t0, &lin.y0, lin.t_end);
        let (want, want_stats) = plain(&solver, &lin.system, lin.t0, &lin.y0, lin.t_end);
        assert_eq!(y.map(|d| d.re).to_vec(), want, "{method:?} linear");
        assert_eq!(stats, want_stats, "{method:?} linear");
    }
}

#[test]
fn robertson_rate_sensitivities_match_central_differences_of_whole_solves() {
    let p = problems::robertson();
    let solver = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-12, 1e-16));
    let rates = p.system.k;
    for control in [
        ValuesOnly,
        Included {
            parameter_scale: rates,
        },
    ] {
        let (y, _) = solve_with_sensitivities(control, &solver, &p.system, p.t0, &p.y0, p.t_end);
        for k in 0..3 {
            let rate = rates[k];
            let dk = 1e-4 * rate;
            let at = |x: f64| {
                let mut s = p.system.clone();
                s.k[k] = x;
                plain(&solver, &s, p.t0, &p.y0, p.t_end).0
            };
            let (hi, lo) = (at(rate + dk), at(rate - dk));
            // Scaled by the rate: the relative sensitivity k ∂y/∂k, of order y itself.
            let want: Vec<f64> = (0..3)
                .map(|i| (hi[i] - lo[i]) / (2.0 * dk) * rate)
                .collect();
            let got: Vec<f64> = column(&y, k).iter().map(|s| s * rate).collect();
            common::assert_close(
                &format!("{control:?} k{} ∂y/∂k", k + 1),
                p.t_end,
                &got,
                &want,
                1e-5,
                1e-12,
            );
        }
    }
}

#[test]
fn a_moving_switch_with_a_reset_gets_its_jump_term() {
    let p = problems::switched();
    let ts = p.system.t_switch;
    // y₁(1) = 0.5 + e^{−2} − 0.5 e^{−2(1−t_s)}, y₂(1) = 1 + e^{−1000} − e^{−1000(1−t_s)},
    // y₃(1) = 1 − t_s.
    let want = [
        -(-2.0 * (1.0 - ts)).exp(),
        -1000.0 * (-1000.0 * (1.0 - ts)).exp(),
        -1.0,
    ];
    // Rosenbrock23, of order 2, resolves the derivatives less well at the same tolerance.
    let cases = [
        (Method::Rodas5P, ValuesOnly, 1e-7),
        (Method::Rodas4, ValuesOnly, 1e-7),
        (Method::Rosenbrock23, ValuesOnly, 1e-5),
        (
            Method::Rodas4,
            Included {
                parameter_scale: [0.1],
            },
            1e-7,
        ),
    ];
    for (method, control, rtol) in cases {
        let solver = Rosenbrock::new(method, Options::tolerances(1e-10, 1e-12));
        let (y, _) = solve_with_sensitivities(control, &solver, &p.system, p.t0, &p.y0, p.t_end);
        common::assert_close(
            &format!("{method:?} {control:?} ∂y/∂t_s"),
            p.t_end,
            &column(&y, 0),
            &want,
            rtol,
            1e-12,
        );
    }
}

#[test]
fn sensitivities_converge_at_the_methods_order_with_fixed_steps() {
    // A mildly stiff linear system, so that fixed steps are in the asymptotic regime.
    let system = LinearStiff::new([-1.0, -3.0, -8.0]);
    let y0 = [1.0, 2.0, 3.0];
    let want = system.exact_sensitivity(&y0, 1.0);
    for (method, order) in [
        (Method::Rodas4, 4.0),
        (Method::Ros3p, 3.0),
        (Method::Rosenbrock23, 2.0),
    ] {
        let hs = [1.0 / 20.0, 1.0 / 40.0, 1.0 / 80.0];
        let errs: Vec<f64> = hs
            .iter()
            .map(|&h| {
                let solver = Rosenbrock::new(method, Options::fixed(h));
                let (y, _) = solve_with_sensitivities(ValuesOnly, &solver, &system, 0.0, &y0, 1.0);
                (0..3)
                    .flat_map(|i| (0..3).map(move |k| (i, k)))
                    .map(|(i, k)| (y[i].eps[k] - want[i][k]).abs())
                    .fold(0.0, f64::max)
            })
            .collect();
        let slope = common::log_log_slope(&hs, &errs);
        assert!(
            (slope - order).abs() < 0.3,
            "{method:?}: sensitivities converge at order {slope:.2}, not {order} (errors {errs:?})"
        );
    }
}
