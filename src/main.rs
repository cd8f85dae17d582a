//! `throwsim`: simulate, search and analyse overarm throws of a model arm.
//!
//! Exit codes: 0 success, 2 bad input (a spec, an argument, an experiment file, a file
//! that is not what it should be), 1 internal failure (a throw whose integration fails,
//! a read or write failing mid-run). A reader that goes away (`throwsim throw --json |
//! head -c 10`) ends the process quietly, by SIGPIPE, as it ends `cat`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod args;
mod commands;
mod failure;
mod figures;
mod view;

use commands::{batch, bench, check, codegen, merge, optimize, report, reproduce, throw};

#[derive(Parser)]
#[command(
    name = "throwsim",
    version,
    about = "Simulated overarm throwing: generated equations of motion, Rosenbrock integration, the thesis's experiments",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a model spec and print a summary of the model.
    Check {
        /// The spec (RON). Default: model-spec/arm.ron of the project the working
        /// directory is in, else the copy built into this binary (the output says which).
        spec: Option<PathBuf>,
    },
    /// Simulate one throw and print its release, range and analyses.
    Throw(throw::ThrowArgs),
    /// Run a batch of throws from an experiment file (resumable; --shard K/N to split).
    Batch(batch::BatchArgs),
    /// Combine the shard outputs of a batch into the file one run would have written.
    Merge(merge::MergeArgs),
    /// Run the thesis's experiments and print them beside the thesis's figures.
    Reproduce(reproduce::ReproduceArgs),
    /// Search activation times (and spec numbers) for the longest acceptable throw.
    Optimize(optimize::OptimizeArgs),
    /// Print the generated equations of motion compiled into this binary.
    Codegen {
        /// Generate from this spec instead of printing the compiled code.
        #[arg(long)]
        spec: Option<PathBuf>,
    },
    /// Time a batch of throws and report throws per second with the range error.
    Bench(bench::BenchArgs),
    /// Write a batch's page (heat maps, ranges, the best throws) to open in a browser.
    Report(report::ReportArgs),
}

/// Let a write to a closed pipe end the process, as it does other Unix tools: Rust starts
/// programs with SIGPIPE ignored, so such a write returns an error, on which `print!`
/// panics (exit 101 and a panic message). Declared here rather than through the libc
/// crate, which nothing else in the build needs: `signal` is POSIX, SIGPIPE is 13 on
/// every Unix (Linux on all architectures, the BSDs, macOS, illumos) and SIG_DFL is 0.
#[cfg(unix)]
fn restore_default_sigpipe() {
    extern "C" {
        fn signal(signum: std::ffi::c_int, handler: usize) -> usize;
    }
    const SIGPIPE: std::ffi::c_int = 13;
    const SIG_DFL: usize = 0;
    // SAFETY: setting the default disposition of a signal has no preconditions; it is
    // done first in main, before any thread or other signal handling exists.
    unsafe {
        signal(SIGPIPE, SIG_DFL);
    }
}

fn main() -> ExitCode {
    #[cfg(unix)]
    restore_default_sigpipe();
    let args = Cli::parse();
    // A forced instruction-set level the CPU lacks is refused here, by name, rather
    // than silently replaced by the detected one (`lanes::Isa::current`).
    let result = lanes::Isa::from_env()
        .map_err(|e| failure::Failure::Input(e.to_string()))
        .and_then(|_| run(args.command));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(failure::exit_code(&e))
        }
    }
}

fn run(command: Command) -> Result<(), failure::Failure> {
    match command {
        Command::Check { spec } => check::check(spec.as_deref()),
        Command::Codegen { spec } => codegen::codegen(spec.as_deref()),
        Command::Throw(a) => throw::throw(&a),
        Command::Batch(a) => batch::batch(&a),
        Command::Merge(a) => merge::merge(&a),
        Command::Reproduce(a) => reproduce::reproduce(&a),
        Command::Optimize(a) => optimize::optimize(&a),
        Command::Bench(a) => bench::bench(&a),
        Command::Report(a) => report::report(&a),
    }
}
