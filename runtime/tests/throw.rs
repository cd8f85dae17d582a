//! Single throws of the bundled arm.

mod common;

use common::*;
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::generated::arm::Arm;
use runtime::reference::ReferenceArm;
use runtime::throw::{simulate, Detail};

#[test]
fn optimal_throw_of_the_bundled_arm() {
    let m = bundled();
    for (rtol, method) in [
        (1e-6, Method::Rodas5P),
        (1e-10, Method::Rodas5P),
        (1e-6, Method::Rodas4),
    ] {
        let solver = Rosenbrock::new(method, Options::tolerances(rtol, rtol * 1e-2));
        let t0 = std::time::Instant::now();
        let th = simulate(
            &m,
            Arm::from_model(&m).unwrap(),
            &m.schedule,
            &solver,
            Detail::Summary,
        )
        .unwrap();
        eprintln!(
            "{method:?} rtol {rtol:e}: {:?} release {} s range {:.4} m speed {:.3} angle {:.2} acceptable {} {:?} work {:?}",
            t0.elapsed(),
            th.release_time_s,
            th.range_m,
            th.release_speed_m_s,
            th.release_angle_deg,
            th.acceptable,
            th.violations,
            th.work
        );
    }
    let solver = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-8, 1e-10));
    let r = simulate(
        &m,
        ReferenceArm::new(&m).unwrap(),
        &m.schedule,
        &solver,
        Detail::Summary,
    )
    .unwrap();
    eprintln!(
        "reference: release {} range {:.4} work {:?}",
        r.release_time_s, r.range_m, r.work
    );
}
