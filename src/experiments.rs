//! `throwsim batch` and `throwsim merge`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use runtime::batch::{self, Progress, RunOptions, Summary};
use runtime::experiment::{parse_experiment, Plan};

use crate::cli::Failure;

#[derive(clap::Args, Debug)]
pub struct BatchArgs {
    /// The experiment file (RON), e.g. experiments/chapter3/SHORT1.ron.
    pub experiment: PathBuf,
    /// Output CSV. Default: out/<experiment name>.csv. A rerun with the same --out
    /// continues where an interrupted run stopped.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Threads (default: all cores). The results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Run only part K of N (1-based), for a job array; `throwsim merge` joins them.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// The experiment file the shards ran.
    pub experiment: PathBuf,
    /// The shards' CSV files.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// The merged CSV.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn load_plan(file: &Path) -> Result<Plan, Failure> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| Failure::Input(format!("{}: {e}", file.display())))?;
    let exp = parse_experiment(&text, file).map_err(|e| Failure::Input(e.to_string()))?;
    let dir = file.parent().unwrap_or(Path::new("."));
    Plan::new(exp, dir).map_err(|e| Failure::Input(format!("{}: {e}", file.display())))
}

fn parse_shard(s: &str) -> Result<(usize, usize), Failure> {
    let bad = || Failure::Input(format!("--shard {s}: expected K/N with 1 <= K <= N"));
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (usize, usize) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if k == 0 || k > n {
        return Err(bad());
    }
    Ok((k - 1, n))
}

pub fn print_summary(plan: &Plan, s: &Summary, out: &Path) {
    println!(
        "{}: {} throws in {} ({} acceptable, {} unacceptable, {} failed){}",
        plan.experiment.name,
        s.total,
        out.display(),
        s.acceptable,
        s.unacceptable,
        s.failed,
        if s.resumed > 0 {
            format!("; {} were already done", s.resumed)
        } else {
            String::new()
        }
    );
    let fresh = s.total - s.resumed;
    if fresh > 0 {
        println!(
            "  {} throws simulated in {:.2} s: {:.0} throws/s",
            fresh,
            s.elapsed.as_secs_f64(),
            fresh as f64 / s.elapsed.as_secs_f64().max(1e-9)
        );
    }
    match &s.best {
        Some((i, values, range, release)) => {
            let inputs: Vec<String> = plan
                .names
                .iter()
                .zip(values)
                .map(|(n, v)| format!("{n}={v}"))
                .collect();
            println!(
                "  best acceptable throw: #{i}, range {range:.3} m, release {release:.3} s, {}",
                if inputs.is_empty() {
                    "(no grid variables)".to_string()
                } else {
                    inputs.join(" ")
                }
            );
        }
        None => println!("  no acceptable throw"),
    }
}

pub fn batch(a: &BatchArgs) -> Result<(), Failure> {
    let plan = load_plan(&a.experiment)?;
    let shard = a.shard.as_deref().map(parse_shard).transpose()?;
    let out = a.out.clone().unwrap_or_else(|| {
        let stem = match shard {
            Some((k, n)) => format!("{}.shard{}of{}.csv", plan.experiment.name, k + 1, n),
            None => format!("{}.csv", plan.experiment.name),
        };
        PathBuf::from("out").join(stem)
    });
    let progress = if a.quiet {
        Progress::Quiet
    } else if std::io::stderr().is_terminal() {
        Progress::Bar
    } else {
        Progress::Lines
    };
    let opts = RunOptions {
        threads: a.threads,
        shard,
        progress,
    };
    let summary = batch::run(&plan, &out, &opts).map_err(|e| Failure::Input(e.to_string()))?;
    print_summary(&plan, &summary, &out);
    Ok(())
}

pub fn merge(a: &MergeArgs) -> Result<(), Failure> {
    let plan = load_plan(&a.experiment)?;
    let n = batch::merge(&plan, &a.shards, &a.out).map_err(|e| Failure::Input(e.to_string()))?;
    println!(
        "{}: {n} throws from {} shards",
        a.out.display(),
        a.shards.len()
    );
    Ok(())
}
