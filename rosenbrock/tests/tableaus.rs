//! The coefficient tables: consistency of the transformed form, the order conditions of
//! Hairer & Wanner II, table 7.1 (up to order 4), and the linear stability function.

#![allow(clippy::needless_range_loop)] // the loops transcribe the stage formulas

use rosenbrock::tableau::{Classical, Tableau, MAX_STAGES};
use rosenbrock::Method;

/// The order conditions of HW II, IV.7, table 7.1 for orders 1..=4, each as
/// (order, computed value, required value), for weights `b`.
fn order_conditions(cl: &Classical, b: &[f64; MAX_STAGES]) -> Vec<(u32, f64, f64)> {
    let s = cl.stages;
    let g = cl.gamma[0][0];
    let alpha = |i: usize, j: usize| if j < i { cl.alpha[i][j] } else { 0.0 };
    // β_ij = α_ij + γ_ij for j < i
    let beta = |i: usize, j: usize| {
        if j < i {
            cl.alpha[i][j] + cl.gamma[i][j]
        } else {
            0.0
        }
    };
    let a_i: Vec<f64> = (0..s).map(|i| (0..s).map(|j| alpha(i, j)).sum()).collect();
    let bp: Vec<f64> = (0..s).map(|i| (0..s).map(|j| beta(i, j)).sum()).collect();
    let sum = |f: &dyn Fn(usize) -> f64| (0..s).map(f).sum::<f64>();
    vec![
        (1, sum(&|j| b[j]), 1.0),
        (2, sum(&|j| b[j] * bp[j]), 0.5 - g),
        (3, sum(&|j| b[j] * a_i[j].powi(2)), 1.0 / 3.0),
        (
            3,
            sum(&|j| b[j] * sum(&|k| beta(j, k) * bp[k])),
            1.0 / 6.0 - g + g * g,
        ),
        (4, sum(&|j| b[j] * a_i[j].powi(3)), 0.25),
        (
            4,
            sum(&|j| b[j] * a_i[j] * sum(&|k| alpha(j, k) * bp[k])),
            1.0 / 8.0 - g / 3.0,
        ),
        (
            4,
            sum(&|j| b[j] * sum(&|k| beta(j, k) * a_i[k].powi(2))),
            1.0 / 12.0 - g / 3.0,
        ),
        (
            4,
            sum(&|j| b[j] * sum(&|k| beta(j, k) * sum(&|l| beta(k, l) * bp[l]))),
            1.0 / 24.0 - g / 2.0 + 1.5 * g * g - g.powi(3),
        ),
    ]
}

fn check_order(name: &str, cl: &Classical, b: &[f64; MAX_STAGES], order: u32) {
    for (k, (p, got, want)) in order_conditions(cl, b).into_iter().enumerate() {
        let holds = (got - want).abs() < 1e-10;
        if p <= order {
            assert!(
                holds,
                "{name}: condition {k} (order {p}) gives {got}, needs {want}"
            );
        }
    }
}

#[test]
fn every_table_satisfies_its_order_conditions() {
    for method in Method::ALL {
        let tab = method.tableau();
        let cl = tab.classical();
        // Table 7.1 stops at order 4; order 5 of Rodas5P is checked by convergence tests.
        check_order(tab.name, &cl, &cl.b, tab.order.min(4));
        check_order(
            &format!("{} embedded", tab.name),
            &cl,
            &cl.b_hat,
            tab.embedded_order.min(4),
        );
    }
}

#[test]
fn the_embedded_low_order_solution_really_is_of_lower_order() {
    // A table whose error weights were zero would pass the condition test above trivially
    // for the embedded solution; make sure the low-order one fails the next order.
    for method in Method::ALL {
        let tab = method.tableau();
        let cl = tab.classical();
        let (low, low_order) = if tab.embedded_order < tab.order {
            (cl.b_hat, tab.embedded_order)
        } else {
            (cl.b, tab.order)
        };
        if low_order >= 4 {
            continue;
        }
        let fails_next = order_conditions(&cl, &low)
            .into_iter()
            .any(|(p, got, want)| p == low_order + 1 && (got - want).abs() > 1e-6);
        assert!(
            fails_next,
            "{}: low-order solution is of order > {low_order}",
            tab.name
        );
    }
}

#[test]
fn stage_times_and_time_coefficients_match_the_classical_row_sums() {
    // c_i = Σ_j α_ij and d_i = Σ_j γ_ij tie a, C, c and d together: a transcription
    // error in any single coefficient breaks one of them.
    for method in Method::ALL {
        let tab = method.tableau();
        let cl = tab.classical();
        for i in 0..tab.stages {
            let alpha_sum: f64 = cl.alpha[i][..i].iter().sum();
            let gamma_sum: f64 = cl.gamma[i][..=i].iter().sum();
            assert!(
                (alpha_sum - tab.c[i]).abs() < 1e-12,
                "{} stage {i}: Σα = {alpha_sum}, c = {}",
                tab.name,
                tab.c[i]
            );
            assert!(
                (gamma_sum - tab.d[i]).abs() < 1e-12,
                "{} stage {i}: Σγ = {gamma_sum}, d = {}",
                tab.name,
                tab.d[i]
            );
        }
    }
}

#[test]
fn rodas_tables_are_stiffly_accurate() {
    for method in [Method::Rodas4, Method::Rodas5P] {
        let tab = method.tableau();
        let s = tab.stages;
        for j in 0..s {
            let expected = if j == s - 1 { 1.0 } else { tab.a[s - 1][j] };
            assert_eq!(tab.m[j], expected, "{} m[{j}]", tab.name);
            assert_eq!(tab.e[j], if j == s - 1 { 1.0 } else { 0.0 });
        }
        assert_eq!(tab.c[s - 1], 1.0);
    }
}

#[test]
fn ros3p_transformation_matches_the_closed_forms() {
    // OrdinaryDiffEq.jl writes ROS3P's transformed coefficients in closed form in terms
    // of 1/γ; our table comes from Lang & Verwer's classical one through
    // Classical::transform. Both must agree.
    let tab = Method::Ros3p.tableau();
    let g = 0.5 + 3f64.sqrt() / 6.0;
    let ig = 1.0 / g;
    let close = |a: f64, b: f64| (a - b).abs() < 1e-13 * (1.0 + b.abs());
    assert!(close(tab.gamma, g));
    assert!(close(tab.a[1][0], ig));
    assert!(close(tab.a[2][0], ig) && tab.a[2][1] == 0.0);
    assert!(close(tab.c_mat[1][0], -ig * ig));
    let tmp = -ig * (2.0 - 0.5 * ig);
    assert!(close(tab.c_mat[2][0], -ig * (1.0 - tmp)));
    assert!(close(tab.c_mat[2][1], tmp));
    let tmp = ig * (2.0 / 3.0 - ig / 6.0);
    let m = [ig * (1.0 + tmp), tmp, ig / 3.0];
    let m_hat = [2.113248654051871, 1.0, 0.4226497308103742];
    for j in 0..3 {
        assert!(close(tab.m[j], m[j]), "m[{j}]");
        assert!((tab.e[j] - (m[j] - m_hat[j])).abs() < 1e-14, "e[{j}]");
    }
    assert!(close(tab.d[1], -0.2113248654051871) && close(tab.d[2], -1.077350269189626));
}

/// R(z): one step of the method on y' = λy, y₀ = 1, z = hλ (exact Jacobian), in the
/// transformed form: (1/γ − z) u_i = z (1 + Σ a_ij u_j) + Σ C_ij u_j, R = 1 + Σ w_i u_i
/// for solution weights w (m, or m − e for the embedded solution).
fn stability(tab: &Tableau, z: num::Complex, embedded: bool) -> num::Complex {
    use num::Complex as C;
    let s = tab.stages;
    let mut u = [C::ZERO; MAX_STAGES];
    for i in 0..s {
        let mut arg = C::ONE;
        let mut coupling = C::ZERO;
        for j in 0..i {
            arg = arg + u[j] * tab.a[i][j];
            coupling = coupling + u[j] * tab.c_mat[i][j];
        }
        u[i] = (z * arg + coupling) / (C::real(1.0 / tab.gamma) - z);
    }
    let mut r = C::ONE;
    for j in 0..s {
        let w = if embedded {
            tab.m[j] - tab.e[j]
        } else {
            tab.m[j]
        };
        r = r + u[j] * w;
    }
    r
}

#[test]
fn stability_function_approximates_exp_to_the_method_order() {
    // R(z) − e^z = C z^{q+1} + … with q ≥ p (the linear problem checks only some of the
    // order conditions, so q may exceed p): halving z divides the error by 2^{q+1}.
    for method in Method::ALL {
        let tab = method.tableau();
        for (embedded, p) in [(false, tab.order), (true, tab.embedded_order)] {
            let err =
                |z: f64| (stability(&tab, num::Complex::real(z), embedded).re - z.exp()).abs();
            let slope = (err(0.2) / err(0.1)).log2();
            let want = f64::from(p + 1);
            assert!(
                slope > want - 0.3,
                "{} (embedded: {embedded}): observed order {slope} of R(z) − e^z, expected {want}",
                tab.name
            );
        }
    }
}

#[test]
fn l_stable_methods_damp_infinitely_stiff_modes_and_all_are_a_stable() {
    for method in Method::ALL {
        let tab = method.tableau();
        let r_inf = stability(&tab, num::Complex::real(-1e12), false).abs();
        match method {
            // Lang & Verwer: ROS3P is A-stable with |R(∞)| = 0.73.
            Method::Ros3p => assert!((r_inf - 0.7320508).abs() < 1e-4, "{r_inf}"),
            _ => assert!(r_inf < 1e-9, "{}: |R(-inf)| = {r_inf}", tab.name),
        }
        // A-stability, sampled: |R| ≤ 1 on the imaginary axis and the negative reals.
        for k in 0..400 {
            let x = 10f64.powf(-3.0 + 9.0 * f64::from(k) / 400.0);
            let on_axis = stability(&tab, num::Complex::new(0.0, x), false).abs();
            let on_reals = stability(&tab, num::Complex::real(-x), false).abs();
            assert!(
                on_axis <= 1.0 + 1e-12,
                "{}: |R({x}i)| = {on_axis}",
                tab.name
            );
            assert!(
                on_reals <= 1.0 + 1e-12,
                "{}: |R(-{x})| = {on_reals}",
                tab.name
            );
        }
    }
}

/// Just enough complex arithmetic for the stability function.
mod num {
    use std::ops::{Add, Div, Mul, Sub};

    #[derive(Clone, Copy, Debug)]
    pub struct Complex {
        pub re: f64,
        pub im: f64,
    }

    impl Complex {
        pub const ZERO: Complex = Complex { re: 0.0, im: 0.0 };
        pub const ONE: Complex = Complex { re: 1.0, im: 0.0 };
        pub fn new(re: f64, im: f64) -> Self {
            Complex { re, im }
        }
        pub fn real(re: f64) -> Self {
            Complex { re, im: 0.0 }
        }
        pub fn abs(self) -> f64 {
            self.re.hypot(self.im)
        }
    }

    impl Add for Complex {
        type Output = Complex;
        fn add(self, o: Complex) -> Complex {
            Complex::new(self.re + o.re, self.im + o.im)
        }
    }

    impl Sub for Complex {
        type Output = Complex;
        fn sub(self, o: Complex) -> Complex {
            Complex::new(self.re - o.re, self.im - o.im)
        }
    }

    impl Mul for Complex {
        type Output = Complex;
        fn mul(self, o: Complex) -> Complex {
            Complex::new(
                self.re * o.re - self.im * o.im,
                self.re * o.im + self.im * o.re,
            )
        }
    }

    impl Mul<f64> for Complex {
        type Output = Complex;
        fn mul(self, o: f64) -> Complex {
            Complex::new(self.re * o, self.im * o)
        }
    }

    impl Div for Complex {
        type Output = Complex;
        fn div(self, o: Complex) -> Complex {
            let d = o.re * o.re + o.im * o.im;
            Complex::new(
                (self.re * o.re + self.im * o.im) / d,
                (self.im * o.re - self.re * o.im) / d,
            )
        }
    }
}

#[test]
fn ros3p_embedded_formula_has_the_same_stability_function() {
    // The root of ROS3P's blind error estimate on linear problems (robustness.rs): with
    // β₂₁ = α₂₁ + γ₂₁ = 0 the first two stages coincide on y' = λy, and the order-2
    // conditions then force R̂ = R. The other methods' estimates see linear errors.
    for method in Method::ALL {
        let tab = method.tableau();
        let diff = [-0.1, -1.0, -10.0, -100.0]
            .map(|z| {
                let z = num::Complex::real(z);
                (stability(&tab, z, false) - stability(&tab, z, true)).abs()
            })
            .into_iter()
            .fold(0.0, f64::max);
        if method == Method::Ros3p {
            assert!(diff < 1e-14, "ROS3P: R − R̂ = {diff:e}");
        } else {
            assert!(diff > 1e-4, "{}: R − R̂ = {diff:e}", tab.name);
        }
    }
}
