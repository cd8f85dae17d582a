//! `throwsim check`: validate a spec and summarise the model.

use std::path::Path;

use crate::args::load;
use crate::failure::Failure;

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
    let compiled = runtime::model::generated::arm::STRUCTURE;
    if m.structure().fingerprint() == compiled {
        println!("  structure: the one compiled into this binary");
    } else {
        println!(
            "  structure: differs from the compiled one; simulating it needs a rebuild with THROWSIM_SPEC={}",
            path.display()
        );
    }
    println!(
        "  lane kernels: compiled for {} on this CPU (it has: {})",
        lanes::Isa::current(),
        lanes::Isa::supported_names()
    );
    Ok(())
}
