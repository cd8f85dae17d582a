//! The subcommands' work, kept out of main.rs so that main only parses arguments.

use std::fmt;
use std::path::{Path, PathBuf};

use model_spec::{Model, SpecError};

/// A failure, with the exit code it maps to.
#[derive(Debug)]
pub enum Failure {
    /// Bad input: exit code 2.
    Input(String),
    /// Something went wrong inside: exit code 1.
    Internal(String),
}

impl Failure {
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Input(_) => 2,
            Failure::Internal(_) => 1,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Input(s) | Failure::Internal(s) => f.write_str(s),
        }
    }
}

impl From<SpecError> for Failure {
    fn from(e: SpecError) -> Self {
        Failure::Input(e.to_string())
    }
}

/// Arguments of a subcommand that this build does not have yet.
#[derive(clap::Args)]
pub struct NotYet {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    _rest: Vec<String>,
}

pub fn not_yet(cmd: &str, issue: &str) -> Result<(), Failure> {
    Err(Failure::Internal(format!(
        "`throwsim {cmd}` is not built yet (issue \"{issue}\"); `throwsim check` and `throwsim codegen` are"
    )))
}

/// The spec named on the command line, or the bundled arm compiled into the binary.
fn load(spec: Option<&Path>) -> Result<(PathBuf, model_spec::ArmSpec, Model), Failure> {
    match spec {
        Some(p) => {
            let (s, m) = model_spec::load_file(p)?;
            Ok((p.to_path_buf(), s, m))
        }
        None => {
            let path = PathBuf::from(model_spec::BUNDLED_ARM_PATH);
            let (s, m) = model_spec::load_str(model_spec::BUNDLED_ARM, &path)?;
            Ok((path, s, m))
        }
    }
}

pub fn check(spec: Option<&Path>) -> Result<(), Failure> {
    let (path, _, m) = load(spec)?;
    println!("{}: valid", path.display());
    println!("  model: {}", m.name);
    println!(
        "  {} segments, {} muscles, {} states (joint angles, joint velocities, CC angles)",
        m.n_segments(),
        m.n_muscles(),
        m.state_dim()
    );
    println!("  segments (proximal to distal):");
    for s in &m.segments {
        let j = &s.joint;
        println!(
            "    {:<10} {:>6.3} kg {:>6.4} m, joint {:<9} limits [{:+.2}, {:+.2}] rad, starts at {:+.3} rad",
            s.name, s.mass_kg, s.length_m, j.name, j.min_angle_rad, j.max_angle_rad, j.initial_angle_rad
        );
    }
    println!("  muscles:");
    for (k, mu) in m.muscles.iter().enumerate() {
        let sched: Vec<String> = m.schedule[k]
            .iter()
            .map(|a| match a.off_s {
                Some(off) => format!("on {:.3}-{:.3} s", a.on_s, off),
                None => format!("on from {:.3} s", a.on_s),
            })
            .collect();
        println!(
            "    {:<4} {:<10} {:<10} MMAX {:>5.1} N·m, limit {:>5.1} N·m, {}",
            mu.name,
            m.segments[mu.joint].joint.name,
            format!("{:?}", mu.side).to_lowercase(),
            mu.mmax_nm,
            mu.torque_limit_nm,
            if sched.is_empty() {
                "never on".to_string()
            } else {
                sched.join(", ")
            }
        );
    }
    println!(
        "  throw: 0 to {} s, release sought every {} ms; landing plane {} m below the shoulder",
        m.end_time_s,
        m.sample_interval_s * 1e3,
        m.landing_plane_below_shoulder_m
    );
    let compiled = runtime::generated::arm::STRUCTURE;
    if m.structure().fingerprint() == compiled {
        println!("  structure: the one compiled into this binary");
    } else {
        println!(
            "  structure: differs from the compiled one; simulating it needs a rebuild with THROWSIM_SPEC={}",
            path.display()
        );
    }
    Ok(())
}

pub fn codegen(spec: Option<&Path>) -> Result<(), Failure> {
    match spec {
        None => print!("{}", runtime::generated::ARM_SOURCE),
        Some(p) => {
            let (_, m) = model_spec::load_file(p)?;
            let src = codegen::generate(&m)
                .map_err(|e| Failure::Input(format!("{}: {e}", p.display())))?;
            print!("{src}");
        }
    }
    Ok(())
}
