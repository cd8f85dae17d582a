//! `throwsim throw`: one throw, its release, range and analyses, as text or JSON, with
//! `--out` (the trajectory, the summary and the figures) and `--html` (a page).

use std::path::{Path, PathBuf};

use frontend::throw::{
    gradient_json, schedule_text, simulate_throw, throw_gradient, throw_json, wrt_numbers,
    DEFAULT_PER_INTERVAL, MAX_PER_INTERVAL,
};
use model_spec::Model;
use rosenbrock::Method;
use runtime::simulate::throw::{simulate, Detail, Throw};
use runtime::study::analysis::{analyse, Analysis, ReleaseSummary};

use crate::args::{
    check_kept_samples, compiled_arm, model_from_args, parse_method, refuse_dash, solver, ModelArgs,
};
use crate::failure::Failure;
use crate::view;

#[derive(clap::Args, Debug)]
pub struct ThrowArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Also write DIR/trajectory.csv (every analysis, every 1 ms), DIR/summary.json (the
    /// --json object) and the figures, each as PNG and SVG.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Samples per release interval (1 ms) for the analyses: work is a quadrature of
    /// power on this grid, so finer is more accurate (1 to 1000).
    #[arg(long, default_value_t = DEFAULT_PER_INTERVAL, value_parser = clap::value_parser!(u32).range(1..=MAX_PER_INTERVAL as i64))]
    pub per_interval: u32,
    /// Also write FILE: one HTML page to open in a browser, the throw animated with its
    /// analyses (`--out DIR` writes it as DIR/report.html).
    #[arg(long, value_name = "FILE")]
    pub html: Option<PathBuf>,
    /// Overlay another schedule on the page: `NAME=ON[:OFF]` entries, comma-separated,
    /// replacing those muscles' schedules as --muscle does. Repeatable, one per throw:
    /// `--compare SE=0.15,EE=0.2,WF=0.22`.
    #[arg(long, value_name = "NAME=ON[:OFF],...")]
    pub compare: Vec<String>,
    /// Also differentiate the range with respect to every on and off time of the schedule
    /// (exact forward sensitivities, docs/gradients.md): a table, or `"gradient"` in the
    /// --json object, keyed as in experiment files (`SE.on_s`, `SF.off_s`).
    #[arg(long)]
    pub gradient: bool,
    /// Also differentiate the range with respect to the spec number at PATH (as --set
    /// names it: `muscles.SE.mmax_nm`, `muscles.EE.sexm_deg`), in its spec unit; implies
    /// --gradient. Repeatable. Numbers that enter the equations of motion alone: the
    /// muscles' (but their torque limits and crossings), the muscle constants, segment
    /// masses and inertias, joint viscosities.
    #[arg(long, value_name = "PATH")]
    pub wrt: Vec<String>,
}

pub fn throw(a: &ThrowArgs) -> Result<(), Failure> {
    refuse_dash(a.out.as_deref(), "a folder of files")?;
    let (path, spec, model) = model_from_args(&a.model)?;
    let method = parse_method(&a.model.method)?;
    let solver = solver(method, a.model.rtol())?;
    let arm = compiled_arm(&model)?;
    check_kept_samples(&model, a.per_interval, "--per-interval")?;
    if let Some(dir) = &a.out {
        // Refuse an unusable --out before the work, not after it.
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::Input(format!("--out {}: {e}", dir.display())))?;
    }
    check_throw_args(a)?;
    let wrt = wrt_numbers(&path, &spec, &arm, &a.wrt)?;
    let (th, an) = simulate_throw(&path, &model, &arm, &solver, a.per_interval)?;
    let at = an.at_release();
    let mut json = throw_json(&path, &model, &th, &at, method, a.model.rtol())?;
    let gradient = if a.gradient || !wrt.is_empty() {
        Some(throw_gradient(&path, &model, &arm, &solver, &wrt)?)
    } else {
        None
    };
    if let (Some(g), Some(o)) = (&gradient, json.as_object_mut()) {
        if let Some(e) = gradient_json(g).as_object() {
            o.extend(e.clone());
        }
    }
    if a.json {
        println!("{json}");
    } else {
        print!(
            "{}",
            throw_summary(&path, &model, &th, method, a.model.rtol())
        );
        print!("{}", release_analysis_text(&model, &at));
        if let Some(g) = &gradient {
            print!("{}", gradient_text(g));
        }
    }
    if let Some(dir) = &a.out {
        let written = write_out(dir, &model, &an, &json)?;
        let list: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        // With --json, stdout carries only the JSON object.
        if a.json {
            eprintln!("wrote {}", list.join(", "));
        } else {
            println!("  wrote       {}", list.join("\n              "));
        }
    }
    for page in throw_pages(a, &model, &th, &an)? {
        let open = format!("open {}", view::file_url(&page));
        if a.json {
            eprintln!("{open}");
        } else {
            println!("  {open}");
        }
    }
    Ok(())
}

/// `--gradient`'s table: d range / d time per schedule time.
fn gradient_text(g: &runtime::simulate::gradient::ThrowGradient) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "  gradient    time          at (s)  d range/d time (m/s)"
    );
    for t in &g.times {
        let d = match (t.d_range_m_per_s, t.why_not) {
            (Some(d), _) if t.one_sided => {
                format!("{d:>+10.3}  (to later times: it is at the start)")
            }
            (Some(d), _) => format!("{d:>+10.3}"),
            (None, Some(why)) => format!("         -  ({why})"),
            (None, None) => "         -".into(),
        };
        let _ = writeln!(s, "              {:<12} {:>7.3}  {d}", t.name, t.value_s);
    }
    if !g.wrt.is_empty() {
        let _ = writeln!(
            s,
            "  gradient    spec number                     value  d range/d number (m per unit)"
        );
        for n in &g.wrt {
            let d = match n.d_range {
                Some(d) => format!("{d:>+12.6}"),
                None => "           -  (the release moves to another sample)".into(),
            };
            let _ = writeln!(s, "              {:<28} {:>9.4}  {d}", n.path, n.value);
        }
    }
    let _ = writeln!(
        s,
        "  margins     limit                      margin   at (s)  largest d/d time"
    );
    for m in &g.margins {
        // The time the margin is most sensitive to.
        let (k, d) =
            m.gradient
                .iter()
                .take(g.times.len())
                .enumerate()
                .fold(
                    (0, 0.0f64),
                    |b, (k, &d)| if d.abs() > b.1.abs() { (k, d) } else { b },
                );
        let _ = writeln!(
            s,
            "              {:<24} {:>+9.4} {:<4} {:>6.3}  {} {:+.3} {}/s",
            m.limit.to_string(),
            m.margin,
            m.limit.unit(),
            m.at_s,
            g.times.get(k).map_or("-", |t| t.name.as_str()),
            d,
            m.limit.unit()
        );
    }
    let _ = writeln!(
        s,
        "              ({} differentiated solve{}, {} steps; +1 m/s: 1 ms later gains 1 mm)",
        g.solves,
        if g.solves == 1 { "" } else { "s" },
        g.work.steps_accepted
    );
    s
}

/// Work per muscle and Table R2-2's quantities per segment, at release.
pub fn release_analysis_text(m: &Model, at: &ReleaseSummary) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "  work up to release (J)  positive  negative       net");
    for (w, mu) in at.muscle_work.iter().zip(&m.muscles) {
        let _ = writeln!(
            s,
            "              {:<4} {:<10} {:>8.2}  {:>8.2}  {:>8.2}",
            w.muscle, m.segments[mu.joint].joint.name, w.positive_j, w.negative_j, w.net_j
        );
    }
    let _ = writeln!(
        s,
        "  energy      gained {:.2} J up to release; viscosity took {:.2} J",
        at.energy_gain_j, -at.viscous_work_j
    );
    let _ = writeln!(
        s,
        "  at release  segment     CM x, y (m)      CM vx, vy (m/s)   ang vel  energy (J): total  transl   rot  kinetic potential"
    );
    for g in &at.segments {
        let _ = writeln!(
            s,
            "              {:<10} ({:+.3}, {:+.3})  ({:+6.3}, {:+6.3})  {:>+6.2}  {:>18.3} {:>7.3} {:>5.3} {:>8.3} {:>9.3}",
            g.segment,
            g.cm_position_m[0],
            g.cm_position_m[1],
            g.cm_velocity_m_s[0],
            g.cm_velocity_m_s[1],
            g.angular_velocity_rad_s,
            g.total_j,
            g.translational_ke_j,
            g.rotational_ke_j,
            g.kinetic_j,
            g.potential_j
        );
    }
    let speeds: Vec<String> = at
        .endpoint_speeds
        .iter()
        .map(|e| format!("{} {:.2}", e.endpoint, e.speed_m_s))
        .collect();
    let _ = writeln!(s, "  speed (m/s) {}", speeds.join(", "));
    s
}

/// `--out DIR`: the per-sample CSV, the JSON summary and the figures.
fn write_out(
    dir: &Path,
    model: &Model,
    an: &Analysis,
    json: &serde_json::Value,
) -> Result<Vec<PathBuf>, Failure> {
    let io = |p: &Path, e: std::io::Error| {
        Failure::Input(format!("--out {}: {}: {e}", dir.display(), p.display()))
    };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let csv = dir.join("trajectory.csv");
    let file = std::fs::File::create(&csv).map_err(|e| io(&csv, e))?;
    an.write_csv(std::io::BufWriter::new(file), an.samples_per_interval)
        .map_err(|e| io(&csv, e))?;
    let summary = dir.join("summary.json");
    let text = serde_json::to_string_pretty(json).map_err(|e| Failure::Internal(e.to_string()))?;
    std::fs::write(&summary, text + "\n").map_err(|e| io(&summary, e))?;
    let mut written = vec![csv, summary];
    let figures = crate::figures::throw::Figures::new(model, an)
        .write(dir)
        .map_err(|e| Failure::Internal(format!("--out {}: a figure failed: {e}", dir.display())))?;
    written.extend(figures);
    Ok(written)
}

/// The readable summary of one throw.
pub fn throw_summary(path: &Path, m: &Model, th: &Throw, method: Method, rtol: f64) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "throw of {} ({})", m.name, path.display());
    let _ = writeln!(s, "  schedule    {}", schedule_text(m).join("; "));
    let _ = writeln!(
        s,
        "  release     {:.3} s{}",
        th.release_time_s,
        if th.release_at_end {
            "  (at the end of the throw: the range may still have been rising)"
        } else {
            ""
        }
    );
    let _ = writeln!(s, "  range       {:.3} m", th.range_m);
    let _ = writeln!(
        s,
        "  ball        {:.3} m/s at {:.2} deg, from ({:.3}, {:.3}) m",
        th.release_speed_m_s,
        th.release_angle_deg,
        th.release_position_m[0],
        th.release_position_m[1]
    );
    let _ = writeln!(s, "  at release  joint       angle (rad)  velocity (rad/s)");
    for (j, seg) in m.segments.iter().enumerate() {
        let _ = writeln!(
            s,
            "              {:<10} {:>+10.3}  {:>+10.2}",
            seg.joint.name, th.joint_angles_rad[j], th.joint_velocities_rad_s[j]
        );
    }
    let _ = writeln!(s, "  peak torque (up to release)");
    for (k, mu) in m.muscles.iter().enumerate() {
        let _ = writeln!(
            s,
            "              {:<4} {:>7.1} N·m at {:.3} s (limit {:.0})",
            mu.name, th.peak_torque_nm[k], th.peak_torque_time_s[k], mu.torque_limit_nm
        );
    }
    // Which samples the limits judged (throw.limits_judged).
    let judged = match m.limits_judged {
        model_spec::LimitsJudged::UpToRelease => "before release",
        model_spec::LimitsJudged::WholeRun => "in the whole run",
    };
    if th.acceptable {
        let _ = writeln!(s, "  acceptable  yes: no Table M3 limit passed {judged}");
    } else {
        let _ = writeln!(
            s,
            "  acceptable  NO: {} limit(s) passed {judged}",
            th.violations.len()
        );
        for v in &th.violations {
            let _ = writeln!(s, "              {v}");
        }
    }
    let w = &th.work;
    let _ = writeln!(
        s,
        "  integrator  {method:?}, rtol {rtol:e}: {} steps ({} rejected), {} f and {} Jacobian evaluations",
        w.steps_accepted + w.steps_rejected,
        w.steps_rejected,
        w.rhs_evals,
        w.jacobian_evals
    );
    s
}

/// `NAME=ON[:OFF],NAME=ON[:OFF]...` of one `--compare`, as `--muscle` arguments.
fn compare_entries(arg: &str) -> Result<Vec<String>, Failure> {
    let entries: Vec<String> = arg
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    if entries.is_empty() {
        return Err(Failure::Input(format!(
            "--compare {arg:?}: no schedule (expected NAME=ON[:OFF],... as --muscle)"
        )));
    }
    Ok(entries)
}

/// The arguments of `throw`'s pages, checked before the work, not after it: the page's
/// folder exists, `--compare` has a page to go on, and each comparison makes a valid model.
fn check_throw_args(a: &ThrowArgs) -> Result<(), Failure> {
    if let Some(page) = &a.html {
        view::check_target(page, "--html")?;
    }
    if !a.compare.is_empty() && a.html.is_none() && a.out.is_none() {
        return Err(Failure::Input(
            "--compare overlays throws on the page: give --html FILE or --out DIR".into(),
        ));
    }
    for arg in &a.compare {
        comparison_model(a, arg)?;
    }
    Ok(())
}

/// The model of one `--compare`: its entries replace the schedules of the muscles they
/// name, after the main throw's --muscle arguments; the spec, its --set overrides and the
/// solver stay the main throw's.
fn comparison_model(a: &ThrowArgs, arg: &str) -> Result<(ModelArgs, Model), Failure> {
    let entries = compare_entries(arg)?;
    let mut args = a.model.clone();
    args.muscles.retain(|m| {
        let name = m.split_once('=').map_or(m.as_str(), |(n, _)| n).trim();
        !entries
            .iter()
            .any(|e| e.split_once('=').map(|(n, _)| n.trim()) == Some(name))
    });
    args.muscles.extend(entries);
    let (_, _, m) =
        model_from_args(&args).map_err(|e| Failure::Input(format!("--compare {arg}: {e}")))?;
    Ok((args, m))
}

/// The pages of `throwsim throw`: `--html FILE` and `DIR/report.html` of `--out DIR`, with
/// each `--compare` schedule simulated as the main throw was and overlaid. Returns the
/// files written.
fn throw_pages(
    a: &ThrowArgs,
    model: &Model,
    throw: &Throw,
    analysis: &Analysis,
) -> Result<Vec<PathBuf>, Failure> {
    let targets: Vec<(PathBuf, &str)> = a
        .html
        .iter()
        .map(|p| (p.clone(), "--html"))
        .chain(a.out.iter().map(|d| (d.join("report.html"), "--out")))
        .collect();
    if targets.is_empty() {
        return Ok(Vec::new());
    }
    let mut others: Vec<(String, Model, Throw, Analysis)> = Vec::new();
    for arg in &a.compare {
        let (args, m) = comparison_model(a, arg)?;
        let method = parse_method(&args.method)?;
        let solver = solver(method, args.rtol())?;
        let arm = compiled_arm(&m)?;
        let detail = Detail::Trajectory {
            per_interval: a.per_interval as usize,
        };
        let th = simulate(&m, arm.clone(), &m.schedule, &solver, detail)
            .map_err(|e| Failure::Internal(format!("--compare {arg}: the throw failed: {e}")))?;
        let an = analyse(&m, &arm, &th)
            .map_err(|e| Failure::Internal(format!("--compare {arg}: {e}")))?;
        others.push((arg.clone(), m, th, an));
    }
    let mut shown = vec![view::Shown {
        label: if a.model.muscles.is_empty() {
            "the spec's schedule".to_string()
        } else {
            a.model.muscles.join(",")
        },
        model,
        throw,
        analysis,
    }];
    shown.extend(others.iter().map(|(label, m, th, an)| view::Shown {
        label: label.clone(),
        model: m,
        throw: th,
        analysis: an,
    }));
    let title = if shown.len() == 1 {
        format!("A throw: {}", shown[0].label)
    } else {
        format!("{} throws overlaid", shown.len())
    };
    let html = view::throw_page(&title, &shown);
    let mut written = Vec::new();
    for (path, flag) in targets {
        written.push(view::write_page(&path, &html, flag)?);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_comparison_is_a_list_of_muscle_arguments() {
        assert_eq!(
            compare_entries("SE=0.15, EE=0.2,WF=0.22").unwrap(),
            ["SE=0.15", "EE=0.2", "WF=0.22"]
        );
        assert!(compare_entries(" , ").is_err());
    }
}
