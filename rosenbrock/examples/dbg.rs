use rosenbrock::{problems, Method, Options, Rosenbrock, System};
struct Scaled<S> {
    inner: S,
    scale: f64,
    diag_only: bool,
}
impl<S: System> System for Scaled<S> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.inner.rhs(t, y, dy)
    }
    fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) {
        self.inner.jacobian(t, y, jac);
        let n = self.dim();
        for j in 0..n {
            for i in 0..n {
                if self.diag_only && i != j {
                    jac[i + n * j] = 0.0
                } else {
                    jac[i + n * j] *= self.scale
                }
            }
        }
    }
    fn is_autonomous(&self) -> bool {
        true
    }
}
fn main() {
    let p = problems::hires();
    for (scale, diag) in [(1.0, false), (0.5, false), (1.0, true), (0.0, false)] {
        for m in Method::ALL {
            let s = Rosenbrock::new(m, Options::tolerances(1e-6, 1e-10));
            let mut y = p.y0.clone();
            let mut sys = Scaled {
                inner: p.system.clone(),
                scale,
                diag_only: diag,
            };
            let r = s.integrate(&mut sys, 0.0, &mut y, p.t_end, &[], |_, _| {});
            let err = y
                .iter()
                .zip(&p.y_end)
                .map(|(a, b)| ((a - b) / b).abs())
                .fold(0.0, f64::max);
            match r { Ok(st) => println!("scale {scale} diag {diag} {}: acc {} rej {} min {:.2e} max {:.2e} err {err:.2e}", m.tableau().name, st.accepted, st.rejected, st.min_step, st.max_step),
            Err(e) => println!("scale {scale} diag {diag} {}: {e}", m.tableau().name) }
        }
    }
}
