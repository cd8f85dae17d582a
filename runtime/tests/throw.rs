//! Single throws of the bundled arm.

mod common;

use common::*;
use rosenbrock::{Method, Options, Rosenbrock};
use runtime::generated::arm::Arm;
use runtime::reference::ReferenceArm;
use runtime::throw::{simulate, Detail};

/// The thesis's optimal schedule on the bundled reading of the model: MODEL-NOTES
/// predicts release at 0.401 s and 15.09 m. Every method and tolerance, and the
/// hand-written model, must find the same throw.
#[test]
fn optimal_throw_of_the_bundled_arm() {
    let m = bundled();
    let tight = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-10, 1e-12));
    let best = simulate(
        &m,
        Arm::from_model(&m).unwrap(),
        &m.schedule,
        &tight,
        Detail::Summary,
    )
    .unwrap();
    assert_eq!(best.release_time_s, 0.401);
    assert!((best.range_m - 15.09).abs() < 0.01, "{}", best.range_m);
    assert!(best.acceptable, "{:?}", best.violations);
    assert!(!best.release_at_end);
    for (rtol, method) in [
        (1e-6, Method::Rodas5P),
        (1e-6, Method::Rodas4),
        (1e-5, Method::Rosenbrock23),
    ] {
        let solver = Rosenbrock::new(method, Options::tolerances(rtol, rtol * 1e-2));
        let th = simulate(
            &m,
            Arm::from_model(&m).unwrap(),
            &m.schedule,
            &solver,
            Detail::Summary,
        )
        .unwrap();
        assert_eq!(th.release_time_s, best.release_time_s, "{method:?}");
        assert!(
            (th.range_m - best.range_m).abs() < 1e-3,
            "{method:?}: {} vs {}",
            th.range_m,
            best.range_m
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
    assert_eq!(r.release_time_s, best.release_time_s);
    assert!(
        (r.range_m - best.range_m).abs() < 1e-5,
        "reference {} vs generated {}",
        r.range_m,
        best.range_m
    );
}

/// A limit passed before release makes the throw unacceptable, and the report names
/// the limit, when it was first passed and by how much.
#[test]
fn a_violated_limit_is_named() {
    let mut m = bundled();
    // The optimal throw's backswing takes the shoulder below −0.5 rad; a joint limit of
    // −0.5 rad must catch it, and an SE torque limit of 60 N·m its peak (≈107 N·m).
    m.segments[0].joint.min_angle_rad = -0.5;
    let se = m.muscle_index("SE").unwrap();
    m.muscles[se].torque_limit_nm = 60.0;
    let solver = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-8, 1e-10));
    let th = simulate(
        &m,
        Arm::from_model(&m).unwrap(),
        &m.schedule,
        &solver,
        Detail::Summary,
    )
    .unwrap();
    assert!(!th.acceptable);
    let names: Vec<&str> = th.violations.iter().map(|v| v.limit.as_str()).collect();
    // Earliest first: SE passes 60 N·m at 0.220 s, the shoulder −0.5 rad at 0.223 s.
    assert_eq!(
        names,
        ["SE torque_limit_nm", "shoulder min_angle_rad"],
        "{:?}",
        th.violations
    );
    let (torque, joint) = (&th.violations[0], &th.violations[1]);
    assert_eq!(joint.limit_value, -0.5);
    assert!(joint.first_time_s > 0.0 && joint.first_time_s < th.release_time_s);
    assert!(joint.max_excess > 0.0);
    assert!((torque.max_excess - (th.peak_torque_nm[se] - 60.0)).abs() < 1e-9);
    assert_eq!(torque.max_excess_time_s, th.peak_torque_time_s[se]);
    // Unchanged limits: the same throw is acceptable.
    let ok = simulate(
        &bundled(),
        Arm::from_model(&bundled()).unwrap(),
        &m.schedule,
        &solver,
        Detail::Summary,
    )
    .unwrap();
    assert!(ok.acceptable);
}
