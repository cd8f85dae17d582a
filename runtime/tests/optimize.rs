//! The optimiser: known minima of analytic functions within bounds, constraints never
//! broken by the returned point, determinism across thread counts, the budget; on the
//! arm, a poor schedule improved and kept acceptable; the start taken from a batch.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use rosenbrock::{Method, Options as SolverOptions, Rosenbrock};
use runtime::study::batch::best_of_batch;
use runtime::study::batch::{self, Progress as BatchProgress, RunOptions};
use runtime::study::experiment::{parse_experiment, Plan};
use runtime::study::optimize::arm::{
    default_vary, optimize_arm, parse_vary, ArmOptions, ArmProblem, Search,
};
use runtime::study::optimize::nelder_mead::{
    minimize, Bounds, Constraints, Eval, Minimum, OptimizeError, Options, Progress, Stop,
};

fn quiet() -> impl FnMut(&Progress) {
    |_| {}
}

fn rosenbrock2(x: &[f64]) -> Eval {
    Eval::feasible((1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2))
}

fn opts(step: f64, n: usize, max_evals: usize) -> Options {
    let mut o = Options::new(vec![step; n]);
    o.max_evals = max_evals;
    o.x_tol_rel = 1e-7;
    o.f_tol = 1e-14;
    o
}

#[test]
fn finds_the_minimum_of_rosenbrocks_banana() {
    let b = Bounds::new(vec![-2.0, -2.0], vec![2.0, 2.0]).unwrap();
    let m = minimize(
        &rosenbrock2,
        &[-1.2, 1.0],
        &b,
        &opts(0.5, 2, 5000),
        &mut quiet(),
    )
    .unwrap();
    let best = m.best_feasible.unwrap();
    assert!((best.x[0] - 1.0).abs() < 1e-4, "{:?}", best.x);
    assert!((best.x[1] - 1.0).abs() < 2e-4, "{:?}", best.x);
    assert!(best.eval.value < 1e-8, "{}", best.eval.value);
    assert_eq!(m.stop, Stop::Converged);
    assert!(m.evaluations <= 5000);
    // The start point is reported as evaluated.
    assert_eq!(m.start.x, vec![-1.2, 1.0]);
    assert!((m.start.eval.value - 24.2).abs() < 1e-9);
}

#[test]
fn stops_on_an_active_bound_of_a_quadratic() {
    // Unconstrained minimum at c, outside the box in three of six variables: the
    // minimum over the box is c projected onto it.
    let c = [2.0, -1.0, 0.5, 0.25, 1.7, 0.6];
    let w = [1.0, 3.0, 2.0, 0.5, 1.5, 1.0];
    let f = |x: &[f64]| {
        Eval::feasible(
            x.iter()
                .zip(c.iter().zip(&w))
                .map(|(x, (c, w))| w * (x - c).powi(2))
                .sum(),
        )
    };
    let b = Bounds::new(vec![0.0; 6], vec![1.0; 6]).unwrap();
    let m = minimize(&f, &[0.5; 6], &b, &opts(0.2, 6, 20_000), &mut quiet()).unwrap();
    let best = m.best_feasible.unwrap();
    let expect = [1.0, 0.0, 0.5, 0.25, 1.0, 0.6];
    for (i, (x, e)) in best.x.iter().zip(expect).enumerate() {
        assert!((x - e).abs() < 1e-5, "x[{i}] = {x}, expected {e}");
        assert!((0.0..=1.0).contains(x), "x[{i}] = {x} outside the bounds");
    }
    // f at the projected point: 1·1 + 3·1 + 1.5·0.49.
    assert!((best.eval.value - (1.0 + 3.0 + 0.735)).abs() < 1e-8);
}

/// Maximise x + y on the unit disc (the constraint active): minimum −√2 at (1, 1)/√2.
fn disc(x: &[f64]) -> Eval {
    let r2 = x[0] * x[0] + x[1] * x[1];
    Eval {
        value: -(x[0] + x[1]),
        violation: (r2 - 1.0).max(0.0),
    }
}

#[test]
fn never_returns_an_infeasible_point() {
    let b = Bounds::new(vec![-2.0, -2.0], vec![2.0, 2.0]).unwrap();
    for constraints in [
        Constraints::FeasibilityFirst,
        Constraints::Penalty { mu: 1.0 },
        Constraints::Penalty { mu: 100.0 },
    ] {
        // From inside and from outside the disc.
        for x0 in [[0.0, 0.0], [1.5, 1.5]] {
            let seen = Mutex::new(Vec::new());
            let f = |x: &[f64]| {
                let e = disc(x);
                seen.lock().unwrap().push((x.to_vec(), e));
                e
            };
            let mut o = opts(0.3, 2, 3000);
            o.constraints = constraints;
            let m = minimize(&f, &x0, &b, &o, &mut quiet()).unwrap();
            let best = m.best_feasible.expect("a feasible point");
            let r2 = best.x[0].powi(2) + best.x[1].powi(2);
            assert!(
                r2 <= 1.0,
                "{constraints:?} from {x0:?}: {:?} outside",
                best.x
            );
            assert_eq!(best.eval.violation, 0.0);
            assert!(
                (best.eval.value + 2f64.sqrt()).abs() < 1e-3,
                "{constraints:?} from {x0:?}: {}",
                best.eval.value
            );
            // It is the best feasible point of all those evaluated.
            let seen = seen.into_inner().unwrap();
            assert_eq!(seen.len(), m.evaluations);
            let min = seen
                .iter()
                .filter(|(_, e)| e.violation == 0.0)
                .map(|(_, e)| e.value)
                .fold(f64::INFINITY, f64::min);
            assert_eq!(best.eval.value, min);
        }
    }
    // With a weak penalty the search's own best is infeasible, and is not the optimum.
    let mut o = opts(0.3, 2, 3000);
    o.constraints = Constraints::Penalty { mu: 0.1 };
    let m = minimize(&disc, &[0.0, 0.0], &b, &o, &mut quiet()).unwrap();
    assert!(m.best.eval.violation > 0.0, "{:?}", m.best);
    let best = m.best_feasible.unwrap();
    assert!(best.x[0].powi(2) + best.x[1].powi(2) <= 1.0);
}

#[test]
fn reports_no_optimum_when_nothing_is_feasible() {
    let b = Bounds::new(vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
    let f = |x: &[f64]| Eval {
        value: x[0],
        violation: 1.0 + x[1],
    };
    let m = minimize(&f, &[0.5, 0.5], &b, &opts(0.1, 2, 500), &mut quiet()).unwrap();
    assert!(m.best_feasible.is_none());
    // It still minimised the violation.
    assert!(m.best.x[1] < 1e-6, "{:?}", m.best.x);
    // Failures (NaN) are ranked last, not returned.
    let g = |x: &[f64]| {
        if x[0] > 0.5 {
            Eval::feasible(f64::NAN)
        } else {
            Eval::feasible(-x[0])
        }
    };
    let m = minimize(&g, &[0.1, 0.1], &b, &opts(0.1, 2, 500), &mut quiet()).unwrap();
    let best = m.best_feasible.unwrap();
    assert!(best.x[0] <= 0.5 && best.eval.value.is_finite());
}

fn run_disc(threads: usize, parallel: bool) -> Minimum {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let b = Bounds::new(vec![-2.0; 5], vec![2.0; 5]).unwrap();
    // Five variables so that the initial simplex and shrinks have work to share.
    let f = |x: &[f64]| {
        let r2: f64 = x.iter().map(|v| v * v).sum();
        Eval {
            value: -x.iter().sum::<f64>() + 0.1 * (x[0] - x[4]).powi(2),
            violation: (r2 - 1.0).max(0.0),
        }
    };
    let mut o = opts(0.3, 5, 1500);
    o.parallel = parallel;
    pool.install(|| minimize(&f, &[0.0; 5], &b, &o, &mut quiet()).unwrap())
}

#[test]
fn is_deterministic_whatever_the_threads() {
    let a = run_disc(1, true);
    let b = run_disc(2, true);
    let c = run_disc(4, true);
    let d = run_disc(2, false);
    assert_eq!(a, b);
    assert_eq!(a, c);
    assert_eq!(a, d);
    assert_eq!(a, run_disc(2, true));
}

#[test]
fn keeps_to_the_budget() {
    let calls = AtomicUsize::new(0);
    let f = |x: &[f64]| {
        calls.fetch_add(1, Ordering::Relaxed);
        rosenbrock2(x)
    };
    let b = Bounds::new(vec![-2.0, -2.0], vec![2.0, 2.0]).unwrap();
    let mut reports = Vec::new();
    let m = minimize(&f, &[-1.2, 1.0], &b, &opts(0.5, 2, 40), &mut |p| {
        reports.push(p.evaluations)
    })
    .unwrap();
    assert_eq!(m.stop, Stop::Budget);
    assert_eq!(calls.load(Ordering::Relaxed), m.evaluations);
    assert!(m.evaluations <= 40);
    // Progress counts never go down and end at the total.
    assert!(reports.windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(*reports.last().unwrap(), m.evaluations);
}

#[test]
fn refuses_bad_arguments() {
    let b = Bounds::new(vec![0.0, 0.0], vec![1.0, 1.0]).unwrap();
    let f = |_: &[f64]| Eval::feasible(0.0);
    let err = |x0: &[f64], o: &Options| match minimize(&f, x0, &b, o, &mut quiet()) {
        Err(OptimizeError::Input(s)) => s,
        other => panic!("{other:?}"),
    };
    assert!(err(&[2.0, 0.5], &opts(0.1, 2, 100)).contains("outside the bounds"));
    assert!(err(&[0.5, 0.5], &opts(0.1, 2, 2)).contains("first simplex"));
    assert!(err(&[0.5, 0.5], &opts(-0.1, 2, 100)).contains("step"));
    assert!(Bounds::new(vec![1.0], vec![0.0]).is_err());
    assert!(Bounds::new(vec![0.0], vec![f64::INFINITY]).is_err());
}

// --- The arm -------------------------------------------------------------------------

fn bundled() -> model_spec::ArmSpec {
    model_spec::load_str(model_spec::BUNDLED_ARM, Path::new("arm.ron"))
        .unwrap()
        .0
}

fn solver(rtol: f64) -> Rosenbrock {
    Rosenbrock::new(Method::Rodas5P, SolverOptions::with_rtol(rtol))
}

#[test]
fn varies_the_nine_activation_times_by_default() {
    let spec = bundled();
    assert_eq!(
        default_vary(&spec),
        [
            "SE.on_s", "EE.on_s", "WF.on_s", "SF.on_s", "SF.off_s", "EF.on_s", "EF.off_s",
            "WE.on_s", "WE.off_s"
        ]
    );
    let p = ArmProblem::new(spec, PathBuf::from("arm.ron"), &[], solver(1e-6), 0.01).unwrap();
    assert_eq!(
        p.start(),
        [0.2, 0.28, 0.27, 0.0, 0.1, 0.0, 0.225, 0.05, 0.25]
    );
    let b = p.bounds();
    assert_eq!(b.lo, vec![0.0; 9]);
    // Onsets before the end of the throw (0.6 s) by a sample; offsets up to it.
    assert!((b.hi[0] - 0.599).abs() < 1e-12 && b.hi[4] == 0.6);
}

#[test]
fn parses_variables_and_refuses_bad_ones() {
    let v = parse_vary("SE.on_s=0.15:0.25").unwrap();
    assert_eq!((v.name.as_str(), v.bounds), ("SE.on_s", Some((0.15, 0.25))));
    assert_eq!(parse_vary(" WE.off_s ").unwrap().bounds, None);
    assert!(parse_vary("SE.speed").is_err());
    assert!(parse_vary("SE.on_s=0.1").is_err());
    let make = |vary: &[&str]| {
        let vary: Vec<String> = vary.iter().map(|s| s.to_string()).collect();
        ArmProblem::new(
            bundled(),
            PathBuf::from("arm.ron"),
            &vary,
            solver(1e-6),
            0.01,
        )
    };
    let msg = |vary: &[&str]| match make(vary) {
        Err(OptimizeError::Input(s)) => s,
        other => panic!("{other:?}"),
    };
    assert!(msg(&["XX.on_s"]).contains("no muscle named"));
    assert!(msg(&["SE.off_s"]).contains("stays on"));
    assert!(msg(&["SE[1].on_s"]).contains("no activation 1"));
    assert!(msg(&["set:muscles.SE.mmax_nm"]).contains("needs bounds"));
    assert!(msg(&["SE.on_s=0.25:0.3"]).contains("outside"));
    assert!(msg(&["SE.on_s", "SE.on_s"]).contains("twice"));
    // A spec number with bounds, and a scale.
    let se0 = bundled().muscles[0].mmax_nm;
    let p = make(&[
        &format!("set:muscles.SE.mmax_nm={}:{}", se0 - 10.0, se0 + 10.0),
        "scale:muscles.EE.mmax_nm=0.9:1.1",
    ])
    .unwrap();
    assert_eq!(p.start(), [se0, 1.0]);
    let spec = p.spec_at(&[se0 + 2.0, 1.05]).unwrap();
    let ee = spec.muscles.iter().find(|m| m.name == "EE").unwrap();
    let se = spec.muscles.iter().find(|m| m.name == "SE").unwrap();
    assert_eq!(se.mmax_nm, se0 + 2.0);
    assert!((ee.mmax_nm - 1.05 * bundled().muscles[2].mmax_nm).abs() < 1e-12);
}

#[test]
fn a_schedule_out_of_order_ranks_after_every_simulated_throw() {
    let mut spec = bundled();
    spec.throw.end_time_s = 0.45;
    let vary = vec!["SF.on_s".to_string(), "SF.off_s".to_string()];
    let p = ArmProblem::new(spec, PathBuf::from("arm.ron"), &vary, solver(1e-6), 0.01).unwrap();
    let good = p.evaluate(&[0.0, 0.1]);
    assert!(good.is_feasible() && good.value < -14.0, "{good:?}");
    let bad = p.evaluate(&[0.1, 0.05]);
    let worse = p.evaluate(&[0.2, 0.05]);
    assert!(bad.violation >= 1e3 && !bad.is_feasible(), "{bad:?}");
    assert!(worse.violation > bad.violation);
}

#[test]
fn improves_a_poor_throw_of_the_arm_and_keeps_it_acceptable() {
    // A short throw and a modest budget keep the test fast.
    let p = poor_three_onsets(1e-6);
    let opts = ArmOptions {
        max_evals: 120,
        ..ArmOptions::default()
    };
    let r = optimize_arm(&p, &opts, &mut quiet()).unwrap();
    let (_, start) = r.start.clone().unwrap();
    assert!(start.acceptable);
    assert!(r.best.acceptable);
    assert!(r.evaluations <= 120);
    assert!(
        r.best.range_m > start.range_m + 1.0,
        "start {:.3} m, final {:.3} m",
        start.range_m,
        r.best.range_m
    );
    // The optimum is what a throw with its schedule gives.
    let model = p.model_at(&r.best_x).unwrap();
    let arm = runtime::model::generated::arm::Arm::from_model(&model).unwrap();
    let th = runtime::simulate::throw::simulate(
        &model,
        arm,
        &model.schedule,
        &p.solver,
        runtime::simulate::throw::Detail::Summary,
    )
    .unwrap();
    assert_eq!(th.range_m, r.best.range_m);
    assert!(th.acceptable);
    for (x, prm) in r.best_x.iter().zip(&p.params) {
        assert!(prm.lo <= *x && *x <= prm.hi);
    }
}

#[test]
fn an_arm_search_with_no_acceptable_throw_returns_none() {
    // A shoulder limit no throw can keep: the start's backswing already passes it.
    let mut spec = bundled();
    spec.throw.end_time_s = 0.3;
    spec.segments[0].joint.min_angle_rad = 0.0;
    let vary = vec!["SE.on_s=0.19:0.21".to_string()];
    let p = ArmProblem::new(spec, PathBuf::from("arm.ron"), &vary, solver(1e-6), 0.005).unwrap();
    let opts = ArmOptions {
        max_evals: 12,
        ..ArmOptions::default()
    };
    match optimize_arm(&p, &opts, &mut quiet()) {
        Err(OptimizeError::NoFeasible(s)) => assert!(s.contains("no acceptable throw"), "{s}"),
        other => panic!("{:?}", other.map(|o| o.best.range_m)),
    }
}

#[test]
fn starts_from_the_best_acceptable_throw_of_a_batch() {
    let text = r#"Experiment(
        name: "opt-start",
        set: ["throw.end_time_s=0.42"],
        grid: [
            List(var: "SE.on_s", values: [0.19, 0.2]),
            Zip([List(var: "WE.on_s", values: [0.05, 0.06]), List(var: "WE.duration_s", values: [0.2, 0.15])]),
        ],
    )"#;
    let exp = parse_experiment(text, Path::new("t.ron")).unwrap();
    let plan = Plan::new(exp, Path::new(".")).unwrap();
    let dir = std::env::temp_dir().join(format!("throwsim-opt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("b.csv");
    let opts = RunOptions {
        threads: 1,
        shard: None,
        progress: BatchProgress::Quiet,
    };
    let summary = batch::run(&plan, &out, &opts).unwrap();
    let csv = std::fs::read_to_string(&out).unwrap();
    let (index, range, spec) = best_of_batch(&plan, &csv, &out).unwrap();
    let (bi, _, br, _) = summary.best.clone().unwrap();
    assert_eq!((index, range), (bi, br));
    // Its spec is the one the batch ran.
    let m = model_spec::check(&spec, Path::new("t.ron")).unwrap();
    assert_eq!(m, plan.model(index).unwrap());
    for i in 0..plan.len() {
        let s = plan.spec(i).unwrap();
        assert_eq!(
            model_spec::check(&s, Path::new("t.ron")).unwrap(),
            plan.model(i).unwrap()
        );
    }
    // Another experiment's CSV is refused, and so is a row whose inputs were edited.
    let other = text.replace("0.19", "0.18");
    let p2 = Plan::new(
        parse_experiment(&other, Path::new("t.ron")).unwrap(),
        Path::new("."),
    )
    .unwrap();
    let e = best_of_batch(&p2, &csv, &out).unwrap_err();
    assert!(e.to_string().contains("does not hold"), "{e}");
    let e = best_of_batch(&plan, "index,x\n", &out).unwrap_err();
    assert!(e.to_string().contains("header"), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}

// --- the gradient search -----------------------------------------------------------------

/// The thesis's poor throw (agonists SE 0.15, EE 0.20, WF 0.22 s) in a 0.45 s run, its
/// three agonist onsets varied.
fn poor_three_onsets(rtol: f64) -> ArmProblem {
    let mut spec = bundled();
    spec.throw.end_time_s = 0.45;
    for (m, t) in [("SE", 0.15), ("EE", 0.2), ("WF", 0.22)] {
        spec.schedule
            .iter_mut()
            .find(|e| e.muscle == m)
            .unwrap()
            .on_s = t;
    }
    let vary: Vec<String> = ["SE.on_s", "EE.on_s", "WF.on_s"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    ArmProblem::new(spec, PathBuf::from("arm.ron"), &vary, solver(rtol), 0.01).unwrap()
}

fn gradient_search(hops: usize) -> ArmOptions {
    ArmOptions {
        search: Search::Gradient,
        hops,
        max_evals: 400,
        ..ArmOptions::default()
    }
}

#[test]
fn the_gradient_search_climbs_to_a_kkt_point_on_the_limits() {
    let p = poor_three_onsets(1e-6);
    let r = optimize_arm(&p, &gradient_search(0), &mut quiet()).unwrap();
    let (_, start) = r.start.clone().unwrap();
    assert!(r.best.acceptable);
    assert!(
        r.best.range_m > start.range_m + 1.0,
        "start {:.3} m, final {:.3} m",
        start.range_m,
        r.best.range_m
    );
    // The optimum is its throw.
    let (model, th) = p.throw_at(&r.best_x).unwrap();
    assert_eq!(th.range_m, r.best.range_m);
    // First-order optimality, from an independent differentiated throw: the range's
    // gradient is a non-negative combination of the gradients of the limits it lies on
    // (here a single one suffices to check: the residual of the best fit is small).
    let arm = runtime::model::generated::arm::Arm::from_model(&model).unwrap();
    let g = runtime::simulate::gradient::simulate_with_gradient(
        &model,
        arm,
        &model.schedule,
        &p.solver,
        runtime::simulate::gradient::GradientSteps::Controlled,
        &[],
    )
    .unwrap();
    let names = ["SE.on_s", "EE.on_s", "WF.on_s"];
    let pick = |v: &dyn Fn(usize) -> f64| -> Vec<f64> {
        names
            .iter()
            .map(|n| v(g.times.iter().position(|t| t.name == *n).unwrap()))
            .collect()
    };
    let d_range = pick(&|k| g.times[k].d_range_followed_m_per_s);
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let active: Vec<_> = g.margins.iter().filter(|m| m.margin.abs() < 1e-4).collect();
    assert!(
        !active.is_empty(),
        "the optimum lies on no limit: {:?}",
        g.margins
    );
    // The least-squares residual of d_range against the active limits' gradients.
    let columns: Vec<Vec<f64>> = active.iter().map(|m| pick(&|k| m.gradient[k])).collect();
    let residual = least_squares_residual(&columns, &d_range);
    assert!(
        residual < 0.02 * norm(&d_range),
        "|r| = {residual} against |∇range| = {}: {d_range:?}, active {:?}",
        norm(&d_range),
        active
            .iter()
            .map(|m| m.limit.to_string())
            .collect::<Vec<_>>()
    );
    eprintln!(
        "{} throws, {} gradients; {:.4} -> {:.4} m; residual {residual:.3e} of {:.3e}; on {:?}",
        r.evaluations,
        r.gradients,
        start.range_m,
        r.best.range_m,
        norm(&d_range),
        active
            .iter()
            .map(|m| m.limit.to_string())
            .collect::<Vec<_>>()
    );
    // The work, so that a regression shows: 11 throws and 11 gradients when written.
    assert!(
        r.gradients <= 16 && r.evaluations <= 16,
        "{} gradients, {} throws",
        r.gradients,
        r.evaluations
    );
    let cost = r.cost.unwrap();
    assert_eq!(cost.gradient_throws, r.gradients);
    assert!(cost.throw_equivalents() > (r.evaluations + r.gradients) as f64);
}

/// |b − A x| for the least-squares x, A given by columns (Gram–Schmidt).
fn least_squares_residual(columns: &[Vec<f64>], b: &[f64]) -> f64 {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut basis: Vec<Vec<f64>> = Vec::new();
    for c in columns {
        let mut v = c.clone();
        for q in &basis {
            let r = dot(q, &v);
            v.iter_mut().zip(q).for_each(|(x, q)| *x -= r * q);
        }
        let n = dot(&v, &v).sqrt();
        if n > 1e-12 {
            basis.push(v.iter().map(|x| x / n).collect());
        }
    }
    let mut r = b.to_vec();
    for q in &basis {
        let c = dot(q, &r);
        r.iter_mut().zip(q).for_each(|(x, q)| *x -= c * q);
    }
    dot(&r, &r).sqrt()
}

#[test]
fn the_gradient_search_is_reproducible_and_its_hops_keep_the_best() {
    let p = poor_three_onsets(1e-6);
    let once = optimize_arm(&p, &gradient_search(2), &mut quiet()).unwrap();
    let again = optimize_arm(&p, &gradient_search(2), &mut quiet()).unwrap();
    assert_eq!(once.best_x, again.best_x);
    assert_eq!(
        (once.evaluations, once.gradients),
        (again.evaluations, again.gradients)
    );
    assert_eq!(once.hops, 2);
    assert!(once.hop_ranges.iter().all(|&r| r <= once.best.range_m));
    let none = optimize_arm(&p, &gradient_search(0), &mut quiet()).unwrap();
    assert!(once.best.range_m >= none.best.range_m);
}

#[test]
fn the_gradient_search_takes_on_and_off_times_only() {
    let vary = vec![
        "SE.on_s".to_string(),
        "set:muscles.SE.mmax_nm=70:90".to_string(),
    ];
    let p = ArmProblem::new(
        bundled(),
        PathBuf::from("arm.ron"),
        &vary,
        solver(1e-6),
        0.01,
    )
    .unwrap();
    match optimize_arm(&p, &gradient_search(0), &mut quiet()) {
        Err(OptimizeError::Input(s)) => assert_eq!(
            s,
            "--vary set:muscles.SE.mmax_nm: the gradient search differentiates on and off times only (MUSCLE.on_s, MUSCLE.off_s); use the Nelder-Mead search for it"
        ),
        other => panic!("{:?}", other.map(|o| o.best.range_m)),
    }
}

// --- CMA-ES --------------------------------------------------------------------------------

fn cma_es(threads: usize, seed: u64) -> ArmOptions {
    ArmOptions {
        search: Search::CmaEs,
        max_evals: 160,
        threads,
        seed,
        ..ArmOptions::default()
    }
}

#[test]
fn cma_es_improves_a_poor_throw_identically_on_any_number_of_threads() {
    let p = poor_three_onsets(1e-6);
    let one = optimize_arm(&p, &cma_es(1, 3), &mut quiet()).unwrap();
    let two = optimize_arm(&p, &cma_es(2, 3), &mut quiet()).unwrap();
    assert_eq!(one.best_x, two.best_x);
    assert_eq!(one.best.range_m, two.best.range_m);
    let (_, start) = one.start.clone().unwrap();
    assert!(one.best.acceptable);
    assert!(
        one.best.range_m > start.range_m + 1.0,
        "start {:.3} m, final {:.3} m",
        start.range_m,
        one.best.range_m
    );
    // The start and whole generations of 16 within the budget of 160.
    assert_eq!((one.evaluations, one.iterations), (145, 9));
    // The throw reported is the throw alone (the search ran it in a lane).
    let (_, th) = p.throw_at(&one.best_x).unwrap();
    assert_eq!(th.range_m, one.best.range_m);
    for (x, prm) in one.best_x.iter().zip(&p.params) {
        assert!(prm.lo <= *x && *x <= prm.hi);
    }
    // Another seed, another search.
    let other = optimize_arm(&p, &cma_es(1, 4), &mut quiet()).unwrap();
    assert_ne!(other.best_x, one.best_x);
}

#[test]
fn cma_es_populations_fill_whole_lanes() {
    let p = poor_three_onsets(1e-6);
    let opts = ArmOptions {
        population: 12,
        ..cma_es(1, 1)
    };
    match optimize_arm(&p, &opts, &mut quiet()) {
        Err(OptimizeError::Input(s)) => assert_eq!(
            s,
            "--population 12: must be a multiple of the lane width, 8"
        ),
        other => panic!("{:?}", other.map(|o| o.best.range_m)),
    }
}

// --- the envelope theorem (Chapter 5 as derivatives) -------------------------------------

#[test]
fn the_envelope_sensitivity_is_the_slope_of_the_re_optimised_range() {
    use runtime::simulate::gradient::spec_number;
    use runtime::study::optimize::envelope::optimum_sensitivity;
    let vary: Vec<String> = ["SE.on_s", "EE.on_s", "WF.on_s"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    // The thesis optimum's agonist onsets re-optimised, the spec number at `x`.
    let optimum = |path: &str, x: Option<f64>| {
        let mut spec = bundled();
        if let Some(x) = x {
            model_spec::apply_override(&mut spec, &format!("{path}={x:?}")).unwrap();
        }
        let p = ArmProblem::new(spec, PathBuf::from("arm.ron"), &vary, solver(1e-8), 0.01).unwrap();
        let r = optimize_arm(&p, &gradient_search(0), &mut quiet()).unwrap();
        (p, r)
    };
    for path in ["muscles.SE.mmax_nm", "muscles.SE.sexm_deg"] {
        let (p, r) = optimum(path, None);
        let arm = runtime::model::generated::arm::Arm::from_model(&r.best_model).unwrap();
        let n = spec_number(&r.best_spec, Path::new("arm.ron"), &arm, path).unwrap();
        let s = optimum_sensitivity(
            &r.best_model,
            &arm,
            &p.solver,
            &vary,
            std::slice::from_ref(&n),
        )
        .unwrap();
        // Small steps: the re-optimised range is smooth only between the changes of its
        // 1 ms release sample (at ±1 % it is not).
        let h = 1e-4 * n.value;
        let up = optimum(path, Some(n.value + h)).1.best.range_m;
        let down = optimum(path, Some(n.value - h)).1.best.range_m;
        let cd = (up - down) / (2.0 * h);
        let (env, held) = (s.d_optimum[0], s.d_range_at_fixed_times[0]);
        eprintln!(
            "{path}: envelope {env:+.6}, re-optimised {cd:+.6}, times held {held:+.6}; on {:?}, residual {:.2e}",
            s.active
                .iter()
                .map(|l| (l.limit.to_string(), l.multiplier))
                .collect::<Vec<_>>(),
            s.kkt_residual_m_per_s
        );
        assert!(
            s.kkt_residual_m_per_s < 1e-3 * s.range_gradient_m_per_s,
            "not a KKT point"
        );
        assert!(
            (env - cd).abs() < 2e-3 * cd.abs(),
            "{path}: envelope {env}, re-optimised {cd}"
        );
        // The limits' multipliers matter: with the times held the slope is another.
        assert!(
            (held - cd).abs() > 0.05 * cd.abs(),
            "{path}: times held {held}, re-optimised {cd}"
        );
    }
}
