//! `throwsim optimize`: a continuous search over activation times (and spec numbers)
//! for the longest acceptable throw, from the spec's schedule or from a batch's best.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use model_spec::Model;
use runtime::simulate::gradient::SpecNumber;
use runtime::simulate::throw::Throw;
use runtime::study::batch::best_of_batch;
use runtime::study::optimize::arm::{
    optimize_arm, ArmOptimum, ArmOptions, ArmProblem, Search, SearchStop,
};
use runtime::study::optimize::envelope::{optimum_sensitivity, OptimumSensitivity};
use runtime::study::optimize::nelder_mead::{Constraints, OptimizeError, Progress};

use crate::args::{self, ModelArgs};
use crate::failure::Failure;

#[derive(clap::Args, Debug)]
pub struct OptimizeArgs {
    /// The spec, the start schedule (`--muscle`), overrides (`--set`) and the integrator.
    #[command(flatten)]
    pub model: ModelArgs,
    /// What to vary, comma-separated or repeated: MUSCLE.on_s, MUSCLE.off_s,
    /// MUSCLE.duration_s, `MUSCLE[k].on_s`, set:PATH=LO:HI, scale:PATH=LO:HI; a time may
    /// take bounds too (SE.on_s=0.15:0.25). Default: every activation time of the
    /// schedule (the thesis arm's nine).
    #[arg(long, value_delimiter = ',', value_name = "VAR[=LO:HI]")]
    pub vary: Vec<String>,
    /// Start from the best acceptable throw of this batch CSV (needs --experiment).
    #[arg(
        long,
        value_name = "CSV",
        requires = "experiment",
        conflicts_with_all = ["spec", "muscles", "sets"]
    )]
    pub from_batch: Option<PathBuf>,
    /// The experiment file that produced --from-batch's CSV.
    #[arg(long, value_name = "FILE", requires = "from_batch")]
    pub experiment: Option<PathBuf>,
    /// The search: `nelder-mead`, a simplex that needs only throws and takes any
    /// variable; `gradient`, trust-region SQP on the exact derivatives of the on and off
    /// times with the limits as constraints; or `cma-es`, a global evolution strategy
    /// whose generations run in SIMD lanes (docs/optimisation.md).
    #[arg(long, value_enum, default_value_t = SearchArg::NelderMead)]
    pub search: SearchArg,
    /// `--search gradient`: runs after the first, each from the best point moved at
    /// random by up to half of --step per time (basin hopping).
    #[arg(long, default_value_t = 3)]
    pub hops: usize,
    /// `--search gradient` and `cma-es`: the seed of the hops and of the samples (the
    /// search is deterministic for a seed, on any number of threads).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// `--search cma-es`: throws a generation, a multiple of the lane width (8).
    #[arg(long, default_value_t = 16)]
    pub population: usize,
    /// Throws to simulate at most (for `--search gradient`, plain and differentiated
    /// throws together).
    #[arg(long, default_value_t = 2000)]
    pub max_evals: usize,
    /// Edge of the initial simplex for a time (s).
    #[arg(long, default_value_t = 0.01)]
    pub step: f64,
    /// Rank unacceptable throws by range minus MU × normalised limit excess instead of
    /// feasibility first (the optimum returned is acceptable either way).
    #[arg(long, value_name = "MU")]
    pub penalty: Option<f64>,
    /// Threads for the throws evaluated together (default: all cores; at most 1024). The
    /// result does not depend on it.
    #[arg(long, default_value_t = 0, value_parser = args::threads_arg)]
    pub threads: usize,
    /// Check the Table M3 limits N times per release interval (1 ms). 1 is the thesis's
    /// rule and a batch's; `throwsim throw` checks at its --per-interval (default 10), so
    /// an optimum on a limit may pass it between 1 ms samples: give 10 to rule that out.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub limit_samples: u32,
    /// Write the optimum's spec (RON) here, for `throwsim throw --spec FILE`.
    #[arg(long, value_name = "FILE")]
    pub save_spec: Option<PathBuf>,
    /// No progress lines.
    #[arg(long)]
    pub quiet: bool,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Also give how the optimum's range moves with the spec number at PATH when the
    /// varied times are re-optimised (`muscles.SE.mmax_nm`; repeatable): the envelope
    /// theorem at the optimum, from one differentiated throw there (docs/gradients.md,
    /// "Chapter 5 as derivatives"). Numbers as `throw --wrt` takes them.
    #[arg(long, value_name = "PATH")]
    pub wrt: Vec<String>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SearchArg {
    NelderMead,
    Gradient,
    CmaEs,
}

fn failure(e: OptimizeError) -> Failure {
    match e {
        OptimizeError::Input(s) => Failure::Input(s),
        OptimizeError::NoFeasible(s) | OptimizeError::Internal(s) => Failure::Internal(s),
    }
}

/// A muscle's activations, e.g. `0.000-0.100` or `from 0.200`.
fn activations(m: &Model, k: usize) -> String {
    let acts: Vec<String> = m.schedule[k]
        .iter()
        .map(|a| match a.off_s {
            Some(off) => format!("{:.4}-{:.4}", a.on_s, off),
            None => format!("from {:.4}", a.on_s),
        })
        .collect();
    if acts.is_empty() {
        "off".into()
    } else {
        acts.join(", ")
    }
}

pub fn optimize(a: &OptimizeArgs) -> Result<(), Failure> {
    let method = args::parse_method(&a.model.method)?;
    let solver = args::solver(method, a.model.rtol())?;
    if a.max_evals == 0 {
        return Err(Failure::Input("--max-evals must be > 0".into()));
    }
    if let Some(mu) = a.penalty {
        if !(mu.is_finite() && mu > 0.0) {
            return Err(Failure::Input(format!("--penalty {mu}: must be > 0")));
        }
    }
    // The start: the spec's schedule with the command line's edits, or a batch's best.
    let (spec_path, spec, origin) = match (&a.from_batch, &a.experiment) {
        (Some(csv), Some(exp)) => {
            let plan = args::load_plan(exp)?;
            // A batch's CSV, which may be large; but a device or a pipe is no batch.
            if !csv.is_file() {
                return Err(Failure::Input(format!(
                    "--from-batch {}: not a regular file (a batch's CSV)",
                    csv.display()
                )));
            }
            let text = std::fs::read_to_string(csv)
                .map_err(|e| Failure::Input(format!("{}: {e}", csv.display())))?;
            let (index, range, spec) = best_of_batch(&plan, &text, csv)?;
            let origin = format!(
                "the best acceptable throw of {} (#{index}, {range:.3} m in the batch, with {} rtol {:e})",
                csv.display(),
                plan.experiment.solver.method,
                plan.experiment.solver.rtol
            );
            (plan.spec_path.clone(), spec, origin)
        }
        _ => {
            let (path, spec, _) = args::model_from_args(&a.model)?;
            let origin = if a.model.muscles.is_empty() {
                "the spec's schedule".to_string()
            } else {
                "the spec's schedule with --muscle edits".to_string()
            };
            (path, spec, origin)
        }
    };
    let mut problem =
        ArmProblem::new(spec, spec_path.clone(), &a.vary, solver, a.step).map_err(failure)?;
    problem.limit_samples = a.limit_samples as usize;
    // The structure must be the compiled one before any search.
    let start_model = problem
        .model_at(&problem.start())
        .map_err(|e| Failure::Input(e.to_string()))?;
    let start_arm = args::compiled_arm(&start_model)?;
    // Refuse an unusable --wrt before the search, not after it.
    frontend::throw::wrt_numbers(&spec_path, &problem.base, &start_arm, &a.wrt)?;
    args::check_kept_samples(&start_model, a.limit_samples, "--limit-samples")?;

    let opts = ArmOptions {
        max_evals: a.max_evals,
        constraints: match a.penalty {
            Some(mu) => Constraints::Penalty { mu },
            None => Constraints::FeasibilityFirst,
        },
        threads: a.threads,
        search: match a.search {
            SearchArg::NelderMead => Search::NelderMead,
            SearchArg::Gradient => Search::Gradient,
            SearchArg::CmaEs => Search::CmaEs,
        },
        hops: a.hops,
        seed: a.seed,
        population: a.population,
        ..ArmOptions::default()
    };
    if a.search != SearchArg::NelderMead && a.penalty.is_some() {
        return Err(Failure::Input(
            "--penalty ranks Nelder-Mead's unacceptable throws; the gradient search keeps the limits as constraints and CMA-ES ranks feasibility first".into(),
        ));
    }
    let threads = crate::args::thread_count(a.threads);
    if !a.quiet {
        eprintln!(
            "optimize: {} variable(s) of {} from {}; up to {} throws on {threads} thread(s)",
            problem.dim(),
            spec_path.display(),
            origin,
            a.max_evals
        );
    }
    let started = Instant::now();
    let mut next_report = 0usize;
    let quiet = a.quiet;
    let mut progress = |p: &Progress| {
        if quiet {
            return;
        }
        let best = p.best_feasible.map(|b| -b.eval.value);
        if p.evaluations >= next_report || p.restarted {
            next_report = (p.evaluations / 100 + 1) * 100;
            let b = match best {
                Some(b) => format!("best acceptable range {b:.4} m"),
                None => "no acceptable throw yet".into(),
            };
            eprintln!(
                "  {:>6} throws, {:>5} iterations, {} restart(s): {b}{}",
                p.evaluations,
                p.iterations,
                p.restarts,
                if p.restarted { " (restart)" } else { "" }
            );
        }
    };
    let result = optimize_arm(&problem, &opts, &mut progress);
    let elapsed = started.elapsed().as_secs_f64();
    let r = result.map_err(failure)?;
    if let Some(f) = &a.save_spec {
        std::fs::write(f, model_spec::to_ron(&r.best_spec))
            .map_err(|e| Failure::Input(format!("--save-spec {}: {e}", f.display())))?;
    }
    let sensitivity = if a.wrt.is_empty() {
        None
    } else {
        let arm = args::compiled_arm(&r.best_model)?;
        let wrt = frontend::throw::wrt_numbers(&spec_path, &r.best_spec, &arm, &a.wrt)?;
        let names: Vec<String> = problem.params.iter().map(|q| q.name.clone()).collect();
        let s = optimum_sensitivity(&r.best_model, &arm, &problem.solver, &names, &wrt).map_err(
            |e| Failure::Internal(format!("the optimum's differentiated throw failed: {e}")),
        )?;
        Some((wrt, s))
    };
    if a.json {
        let mut v = json(&problem, &r, &origin, method, a, elapsed, threads)?;
        if let (Some((wrt, s)), Some(o)) = (&sensitivity, v.as_object_mut()) {
            o.extend(sensitivity_json(wrt, s));
        }
        println!("{v}");
    } else {
        print!(
            "{}",
            summary(&problem, &r, &origin, method, a, elapsed, threads)
        );
        if let Some((wrt, s)) = &sensitivity {
            print!("{}", sensitivity_text(wrt, s));
        }
    }
    Ok(())
}

/// `--wrt`'s keys: `"sensitivity"`, dL*/dp of the re-optimised range per spec number (m
/// per the number's unit) by its path; `"sensitivity_at_fixed_times"`, ∂L/∂p with the
/// times held; `"sensitivity_active_limits"`, the limits the optimum sits on with their
/// multipliers (m per the limit's unit); `"sensitivity_kkt_residual_m_per_s"` and
/// `"range_gradient_m_per_s"`, how nearly the optimum is a KKT point.
fn sensitivity_json(
    wrt: &[SpecNumber],
    s: &OptimumSensitivity,
) -> serde_json::Map<String, serde_json::Value> {
    let by_path = |v: &[f64]| -> serde_json::Map<String, serde_json::Value> {
        wrt.iter()
            .zip(v)
            .map(|(n, d)| (n.path.clone(), serde_json::json!(d)))
            .collect()
    };
    let mut o = serde_json::Map::new();
    o.insert("sensitivity".into(), by_path(&s.d_optimum).into());
    o.insert(
        "sensitivity_at_fixed_times".into(),
        by_path(&s.d_range_at_fixed_times).into(),
    );
    o.insert(
        "sensitivity_active_limits".into(),
        s.active
            .iter()
            .map(|l| {
                serde_json::json!({
                    "limit": l.limit.to_string(),
                    "unit": l.limit.unit(),
                    "margin": l.margin,
                    "multiplier": l.multiplier,
                })
            })
            .collect::<Vec<_>>()
            .into(),
    );
    o.insert(
        "sensitivity_kkt_residual_m_per_s".into(),
        serde_json::json!(s.kkt_residual_m_per_s),
    );
    o.insert(
        "range_gradient_m_per_s".into(),
        serde_json::json!(s.range_gradient_m_per_s),
    );
    o
}

/// `--wrt`'s table: per spec number, the re-optimised range's change and the change with
/// the times held, per unit and per 1 % of the number.
fn sensitivity_text(wrt: &[SpecNumber], s: &OptimumSensitivity) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "  sensitivity of the optimum (envelope theorem; m per unit, and per +1 % of the number)"
    );
    let _ = writeln!(
        t,
        "              {:<28} {:>9}  {:>12} {:>10}  {:>12}",
        "spec number", "value", "re-optimised", "per 1 %", "times held"
    );
    for (k, n) in wrt.iter().enumerate() {
        let _ = writeln!(
            t,
            "              {:<28} {:>9.4}  {:>+12.6} {:>+10.5}  {:>+12.6}",
            n.path,
            n.value,
            s.d_optimum[k],
            s.d_optimum[k] * 0.01 * n.value,
            s.d_range_at_fixed_times[k]
        );
    }
    let active: Vec<String> = s
        .active
        .iter()
        .map(|l| format!("{} (λ {:.4} m/{})", l.limit, l.multiplier, l.limit.unit()))
        .collect();
    let _ = writeln!(
        t,
        "              on the limits: {}",
        if active.is_empty() {
            "none".to_string()
        } else {
            active.join(", ")
        }
    );
    let _ = writeln!(
        t,
        "              KKT residual {:.3} m/s against a range gradient of {:.3} m/s{}",
        s.kkt_residual_m_per_s,
        s.range_gradient_m_per_s,
        if s.kkt_residual_m_per_s > 0.01 * s.range_gradient_m_per_s.max(1.0) {
            ": not an optimum's, so not the envelope's sensitivity (try --search gradient)"
        } else {
            ""
        }
    );
    t
}

fn start_throw(r: &ArmOptimum) -> Option<&(Model, Throw)> {
    r.start.as_ref().ok()
}

fn summary(
    p: &ArmProblem,
    r: &ArmOptimum,
    origin: &str,
    method: rosenbrock::Method,
    a: &OptimizeArgs,
    elapsed: f64,
    threads: usize,
) -> String {
    let mut s = String::new();
    let m = &r.best_model;
    let _ = writeln!(s, "optimize {} ({})", m.name, p.spec_path.display());
    let _ = writeln!(s, "  start       {origin}");
    let _ = writeln!(
        s,
        "  {:<28} {:>10} {:>10} {:>10}   bounds",
        "variable", "start", "final", "change"
    );
    for (k, prm) in p.params.iter().enumerate() {
        let (x0, x1) = (r.start_x[k], r.best_x[k]);
        let change = match prm.var {
            runtime::study::experiment::Variable::Set(_)
            | runtime::study::experiment::Variable::Scale(_)
            | runtime::study::experiment::Variable::Level { .. } => {
                format!("{:+.4}", x1 - x0)
            }
            _ => format!("{:+.2} ms", (x1 - x0) * 1e3),
        };
        let _ = writeln!(
            s,
            "  {:<28} {:>10.4} {:>10.4} {:>10}   [{}, {}]",
            prm.name, x0, x1, change, prm.lo, prm.hi
        );
    }
    let _ = writeln!(s, "  schedule (s)");
    let start_model = start_throw(r).map(|(m, _)| m);
    for (k, mu) in m.muscles.iter().enumerate() {
        let before = start_model.map_or("(invalid)".to_string(), |sm| activations(sm, k));
        let _ = writeln!(
            s,
            "              {:<4} {:<24} -> {}",
            mu.name,
            before,
            activations(m, k)
        );
    }
    let b = &r.best;
    match start_throw(r) {
        Some((_, st)) => {
            let gain = b.range_m - st.range_m;
            let _ = writeln!(
                s,
                "  range       {:.4} m -> {:.4} m: {:+.4} m ({:+.2} %)",
                st.range_m,
                b.range_m,
                gain,
                100.0 * gain / st.range_m
            );
            let _ = writeln!(
                s,
                "  release     {:.3} s -> {:.3} s{}",
                st.release_time_s,
                b.release_time_s,
                if b.release_at_end {
                    "  (at the end of the throw: the range may still have been rising)"
                } else {
                    ""
                }
            );
            let _ = writeln!(
                s,
                "  ball        {:.3} m/s at {:.2} deg -> {:.3} m/s at {:.2} deg",
                st.release_speed_m_s,
                st.release_angle_deg,
                b.release_speed_m_s,
                b.release_angle_deg
            );
            let _ = writeln!(
                s,
                "  acceptable  {} -> yes",
                if st.acceptable {
                    "yes".to_string()
                } else {
                    format!(
                        "NO ({})",
                        st.violations
                            .first()
                            .map(|v| v.to_string())
                            .unwrap_or_default()
                    )
                }
            );
        }
        None => {
            let _ = writeln!(
                s,
                "  range       start not simulated ({}) -> {:.4} m",
                r.start
                    .as_ref()
                    .err()
                    .map_or(String::new(), |e| e.to_string()),
                b.range_m
            );
            let _ = writeln!(s, "  release     {:.3} s", b.release_time_s);
            let _ = writeln!(s, "  acceptable  yes");
        }
    }
    let muscles: Vec<String> = m
        .muscles
        .iter()
        .enumerate()
        .flat_map(|(k, mu)| {
            m.schedule[k].iter().map(move |act| match act.off_s {
                Some(off) => format!("--muscle {}={}:{}", mu.name, act.on_s, off),
                None => format!("--muscle {}={}", mu.name, act.on_s),
            })
        })
        .collect();
    let _ = writeln!(s, "  as flags    {}", muscles.join(" "));
    if let Some(f) = &a.save_spec {
        let _ = writeln!(s, "  spec        written to {}", f.display());
    }
    match (&r.stop, &r.cost) {
        (SearchStop::Gradient(stop), Some(cost)) => {
            let _ = writeln!(
                s,
                "  search      gradient: {} throws and {} gradients ({:.0} throw-equivalents), {} iterations, {} restart(s), {} hop(s), stopped: {stop:?}; {:.2} s",
                r.evaluations,
                r.gradients,
                cost.throw_equivalents(),
                r.iterations,
                r.restarts,
                r.hops,
                elapsed
            );
            if !r.hop_ranges.is_empty() {
                let ranges: Vec<String> = r.hop_ranges.iter().map(|v| format!("{v:.4}")).collect();
                let _ = writeln!(s, "  hops        reached {} m", ranges.join(", "));
            }
        }
        (stop, _) => {
            let stop = match stop {
                SearchStop::NelderMead(s) => format!("{s:?}"),
                SearchStop::Gradient(s) => format!("{s:?}"),
                SearchStop::CmaEs(s) => format!("{s:?}"),
            };
            let (iterations, restarts) = match a.search {
                SearchArg::CmaEs => ("generations", String::new()),
                _ => ("iterations", format!(", {} restart(s)", r.restarts)),
            };
            let _ = writeln!(
                s,
                "  search      {} throws evaluated, {} {iterations}{restarts}, stopped: {stop}; {:.2} s on {threads} thread(s)",
                r.evaluations, r.iterations, elapsed
            );
        }
    }
    let _ = writeln!(
        s,
        "  integrator  {method:?}, rtol {:e}; limits checked {} time(s) per {} ms; {}",
        a.model.rtol(),
        a.limit_samples,
        m.sample_interval_s * 1e3,
        match (a.search, a.penalty) {
            (SearchArg::Gradient, _) => "limits as constraints".into(),
            (SearchArg::CmaEs, _) => format!(
                "feasibility first; {} throws a generation in lanes, seed {}",
                a.population, a.seed
            ),
            (_, Some(mu)) => format!("penalty {mu} x normalised limit excess"),
            (_, None) => "feasibility first".into(),
        }
    );
    s
}

fn json(
    p: &ArmProblem,
    r: &ArmOptimum,
    origin: &str,
    method: rosenbrock::Method,
    a: &OptimizeArgs,
    elapsed: f64,
    threads: usize,
) -> Result<serde_json::Value, Failure> {
    let to = |v: &Throw| serde_json::to_value(v).map_err(|e| Failure::Internal(e.to_string()));
    let sched = |m: &Model| -> Vec<String> {
        m.muscles
            .iter()
            .enumerate()
            .map(|(k, mu)| format!("{} {}", mu.name, activations(m, k)))
            .collect()
    };
    let (start_throw, start_schedule, start_error) = match &r.start {
        Ok((m, t)) => (to(t)?, serde_json::json!(sched(m)), serde_json::Value::Null),
        Err(e) => (
            serde_json::Value::Null,
            serde_json::Value::Null,
            serde_json::json!(e.to_string()),
        ),
    };
    let improvement = r
        .start
        .as_ref()
        .ok()
        .map(|(_, t)| r.best.range_m - t.range_m);
    let v = serde_json::json!({
        "spec": p.spec_path.display().to_string(),
        "start_from": origin,
        "variables": p.params.iter().map(|q| serde_json::json!({
            "name": q.name, "lo": q.lo, "hi": q.hi, "step": q.step,
        })).collect::<Vec<_>>(),
        "start_x": r.start_x,
        "final_x": r.best_x,
        "start_schedule": start_schedule,
        "final_schedule": sched(&r.best_model),
        "start": start_throw,
        "start_error": start_error,
        "final": to(&r.best)?,
        "start_range_m": r.start.as_ref().ok().map(|(_, t)| t.range_m),
        "final_range_m": r.best.range_m,
        "improvement_m": improvement,
        "improvement_percent": r.start.as_ref().ok().map(|(_, t)| 100.0 * (r.best.range_m - t.range_m) / t.range_m),
        "release_time_s": r.best.release_time_s,
        "acceptable": r.best.acceptable,
        "evaluations": r.evaluations,
        "iterations": r.iterations,
        "restarts": r.restarts,
        "stop": r.stop,
        "wall_time_s": elapsed,
        "threads": threads,
        "method": format!("{method:?}"),
        "rtol": a.model.rtol(),
        "limit_samples": a.limit_samples,
        "constraints": match (a.search, a.penalty) {
            (SearchArg::Gradient, _) => "limits as constraints".to_string(),
            (SearchArg::CmaEs, _) => "feasibility first".to_string(),
            (_, Some(mu)) => format!("penalty {mu}"),
            (_, None) => "feasibility first".into(),
        },
        "search": match a.search {
            SearchArg::NelderMead => "nelder-mead",
            SearchArg::Gradient => "gradient",
            SearchArg::CmaEs => "cma-es",
        },
        "gradients": r.gradients,
        "hops": r.hops,
        "hop_ranges_m": r.hop_ranges,
        "cost": r.cost,
        "throw_equivalents": r.cost.map_or(r.evaluations as f64, |c| c.throw_equivalents()),
    });
    Ok(v)
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Wrap {
        #[command(flatten)]
        a: OptimizeArgs,
    }

    fn parse(args: &[&str]) -> Result<OptimizeArgs, clap::Error> {
        Wrap::try_parse_from(std::iter::once("optimize").chain(args.iter().copied())).map(|w| w.a)
    }

    #[test]
    fn arguments() {
        let a = parse(&["--vary", "SE.on_s,EE.on_s", "--vary", "WF.on_s=0.2:0.3"]).unwrap();
        assert_eq!(a.vary, ["SE.on_s", "EE.on_s", "WF.on_s=0.2:0.3"]);
        assert_eq!(
            (a.max_evals, a.limit_samples, a.model.rtol()),
            (2000, 1, 1e-8)
        );
        // --from-batch needs its experiment and takes no other start.
        assert!(parse(&["--from-batch", "b.csv"]).is_err());
        assert!(parse(&["--experiment", "e.ron"]).is_err());
        assert!(parse(&["--from-batch", "b.csv", "--experiment", "e.ron"]).is_ok());
        assert!(parse(&[
            "--from-batch",
            "b.csv",
            "--experiment",
            "e.ron",
            "--muscle",
            "SE=0.2"
        ])
        .is_err());
        assert!(parse(&["--limit-samples", "0"]).is_err());
    }

    #[test]
    fn bad_input_is_exit_code_2() {
        let run = |args: &[&str]| {
            crate::failure::exit_code(&optimize(&parse(args).unwrap()).unwrap_err())
        };
        assert_eq!(run(&["--vary", "XX.on_s", "--quiet"]), 2);
        assert_eq!(run(&["--vary", "set:muscles.SE.mmax_nm", "--quiet"]), 2);
        assert_eq!(run(&["--max-evals", "0", "--quiet"]), 2);
        assert_eq!(run(&["--penalty=-1", "--quiet"]), 2);
        assert_eq!(run(&["--rtol", "2", "--quiet"]), 2);
        assert_eq!(
            run(&[
                "--from-batch",
                "/nonexistent/b.csv",
                "--experiment",
                "experiments/optimize_start.ron",
                "--quiet"
            ]),
            2
        );
        // No acceptable throw: exit code 1.
        assert_eq!(
            run(&[
                "--set",
                "segments.upper_arm.joint.min_angle_rad=0",
                "--set",
                "throw.end_time_s=0.3",
                "--vary",
                "SE.on_s=0.19:0.21",
                "--max-evals",
                "20",
                "--quiet"
            ]),
            1
        );
    }
}
