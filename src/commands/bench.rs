//! `throwsim bench`: throws per second for users without criterion, always with the
//! accuracy that speed bought (the worst range error against a tight solution).

use std::time::Instant;

use rayon::prelude::*;
use runtime::model::generated::arm::Arm;
use runtime::simulate::lanes::simulate_many;
use runtime::simulate::throw::{simulate, Detail};

use crate::args::{self, ModelArgs};
use crate::failure::Failure;

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Throws in the batch: the spec's schedule with every onset and offset moved by a
    /// random amount of up to ±`--jitter` seconds (fixed seed: the same batch each run).
    #[arg(long, short = 'n', default_value_t = 2000)]
    pub throws: usize,
    /// Largest shift of an activation time (s).
    #[arg(long, default_value_t = runtime::study::batch::VARIED_JITTER_S)]
    pub jitter: f64,
    /// Threads (0: all cores; at most 1024).
    #[arg(long, default_value_t = 1, value_parser = args::threads_arg)]
    pub threads: usize,
    /// Throws whose range is also computed at rtol 1e-12 to measure the error (the worst
    /// of these is reported).
    #[arg(long, default_value_t = 64)]
    pub check: usize,
    /// How to integrate: `lanes` (several throws at once in SIMD lanes, as `batch` does),
    /// `scalar` (one throw at a time, as `throw` does) or `both` (each, same throws).
    #[arg(long, default_value = "both")]
    pub engine: String,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// One timed pass over the batch.
struct Pass {
    secs: f64,
    results: Vec<Result<runtime::simulate::throw::Throw, String>>,
}

/// `bench`'s default `--rtol`: the loosest of those measured at which Rodas5P keeps every
/// one of 1024 varied throws within 1 mm of the rtol-1e-12 range (worst 0.96 mm; at 1e-4
/// it is 1.16 mm). `cargo run --release --example levers -- 1024` measures it again.
const FAST_RTOL: f64 = 5e-5;

pub fn bench(a: &BenchArgs) -> Result<(), Failure> {
    let (_, _, base) = args::model_from_args(&a.model)?;
    let method = args::parse_method(&a.model.method)?;
    let rtol = a.model.rtol.unwrap_or(FAST_RTOL);
    let solver = args::solver(method, rtol)?;
    let tight = args::solver(rosenbrock::Method::Rodas5P, 1e-12)?;
    args::compiled_arm(&base)?;
    if a.throws == 0 {
        return Err(Failure::Input("--throws must be at least 1".into()));
    }
    let models = runtime::study::batch::varied(&base, a.throws, a.jitter);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads)
        .build()
        .map_err(|e| Failure::Internal(e.to_string()))?;
    let threads = pool.current_num_threads();
    let run = |m: &model_spec::Model, s: &rosenbrock::Rosenbrock| {
        let arm = Arm::from_model(m).map_err(|e| e.to_string())?;
        simulate(m, arm, &m.schedule, s, Detail::Summary).map_err(|e| e.to_string())
    };
    let (lanes, scalar) = match a.engine.as_str() {
        "both" => (true, true),
        "lanes" => (true, false),
        "scalar" => (false, true),
        other => {
            return Err(Failure::Input(format!(
                "--engine {other:?}: lanes, scalar or both"
            )))
        }
    };
    // Blocks of a few lane-fulls per task, as `batch` runs them.
    let block = 4 * runtime::simulate::lanes::LANES;
    let refs: Vec<&model_spec::Model> = models.iter().collect();
    let lane_pass = lanes.then(|| {
        let started = Instant::now();
        let results: Vec<Result<runtime::simulate::throw::Throw, String>> = pool.install(|| {
            refs.par_chunks(block)
                .flat_map_iter(|b| simulate_many(b, &solver))
                .map(|r| r.map_err(|e| e.to_string()))
                .collect()
        });
        Pass {
            secs: started.elapsed().as_secs_f64(),
            results,
        }
    });
    let scalar_pass = scalar.then(|| {
        let started = Instant::now();
        let results: Vec<Result<runtime::simulate::throw::Throw, String>> =
            pool.install(|| models.par_iter().map(|m| run(m, &solver)).collect());
        Pass {
            secs: started.elapsed().as_secs_f64(),
            results,
        }
    });
    if let (Some(l), Some(s)) = (&lane_pass, &scalar_pass) {
        // The two engines compute the same numbers (tests/lanes.rs); say so if not.
        let differ = l
            .results
            .iter()
            .zip(&s.results)
            .filter(|(a, b)| match (a, b) {
                (Ok(a), Ok(b)) => a.range_m.to_bits() != b.range_m.to_bits(),
                (Err(_), Err(_)) => false,
                _ => true,
            })
            .count();
        if differ > 0 {
            return Err(Failure::Internal(format!(
                "{differ} throws differ between lanes and one at a time"
            )));
        }
    }
    let main = lane_pass
        .as_ref()
        .or(scalar_pass.as_ref())
        .expect("an engine ran");
    let (secs, results) = (main.secs, &main.results);
    let failed = results.iter().filter(|r| r.is_err()).count();
    let checked = a.check.min(a.throws);
    let mut worst: f64 = 0.0;
    let errors: Vec<f64> = pool.install(|| {
        (0..checked)
            .into_par_iter()
            .filter_map(|i| match (&results[i], run(&models[i], &tight)) {
                (Ok(fast), Ok(exact)) => Some((fast.range_m - exact.range_m).abs()),
                _ => None,
            })
            .collect()
    });
    for e in &errors {
        worst = worst.max(*e);
    }
    let steps: usize = results
        .iter()
        .flatten()
        .map(|t| t.work.steps_accepted + t.work.steps_rejected)
        .sum();
    let ok = a.throws - failed;
    let rate = a.throws as f64 / secs;
    let scalar_rate = scalar_pass.as_ref().map(|p| a.throws as f64 / p.secs);
    let engine = if lane_pass.is_some() {
        format!("{} SIMD lanes", runtime::simulate::lanes::LANES)
    } else {
        "one throw at a time".to_string()
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if a.json {
        let v = serde_json::json!({
            "throws": a.throws,
            "engine": engine,
            "throws_per_s": rate,
            "throws_per_s_per_thread": rate / threads as f64,
            "throws_per_s_one_at_a_time": scalar_rate,
            "seconds": secs,
            "range_error_m": worst,
            "range_error_checked_throws": errors.len(),
            "failed": failed,
            "mean_steps": steps as f64 / ok.max(1) as f64,
            "threads": threads,
            "cores": cores,
            "method": format!("{method:?}"),
            "rtol": rtol,
            "isa": lanes::Isa::current().name(),
        });
        println!("{v}");
    } else {
        println!(
            "{} throws in {secs:.3} s on {threads} thread(s) ({cores} cores here), {engine}: {rate:.0} throws/s, {:.0} per thread",
            a.throws,
            rate / threads as f64
        );
        if lane_pass.is_some() {
            println!(
                "  lane kernels compiled for {} (this CPU has: {}; {} forces one)",
                lanes::Isa::current(),
                lanes::Isa::supported_names(),
                lanes::ISA_ENV
            );
        }
        if let (Some(sr), true) = (scalar_rate, lane_pass.is_some()) {
            println!(
                "  one throw at a time: {sr:.0} throws/s ({:.2}x slower), the same numbers",
                rate / sr
            );
        }
        println!(
            "  {method:?} at rtol {:e}: worst range error {worst:.2e} m over {} throws checked against rtol 1e-12; {:.0} steps a throw; {failed} failed",
            rtol,
            errors.len(),
            steps as f64 / ok.max(1) as f64
        );
    }
    Ok(())
}
