//! One throw as `throwsim throw` runs it: simulated with its trajectory kept, analysed,
//! and its `--json` object.

use std::path::Path;

use model_spec::{ArmSpec, Model};
use rosenbrock::{Method, Rosenbrock};
use runtime::model::generated::arm::Arm;
use runtime::simulate::gradient::{
    simulate_with_gradient, spec_number, GradientSteps, SpecNumber, ThrowGradient,
};
use runtime::simulate::throw::{simulate, Detail, Throw};
use runtime::study::analysis::{analyse, Analysis, ReleaseSummary};

use crate::failure::Failure;

/// The relative tolerance of a throw when none is given (`--rtol`).
pub const DEFAULT_RTOL: f64 = 1e-8;

/// Samples per release interval (1 ms) for a throw's analyses when none is given
/// (`--per-interval`): work is a quadrature of power on this grid.
pub const DEFAULT_PER_INTERVAL: u32 = 10;

/// Most samples per release interval a throw may ask for.
pub const MAX_PER_INTERVAL: u32 = 1000;

/// Simulate one throw of `model` (read from `path`) with its trajectory,
/// `per_interval` samples per release interval, and analyse it. A throw with no range
/// is the inputs' doing; an integration that fails is not.
pub fn simulate_throw(
    path: &Path,
    model: &Model,
    arm: &Arm,
    solver: &Rosenbrock,
    per_interval: u32,
) -> Result<(Throw, Analysis), Failure> {
    // The summary reports work and energies, so the motion is always kept and analysed.
    let detail = Detail::Trajectory {
        per_interval: per_interval as usize,
    };
    let th = simulate(model, arm.clone(), &model.schedule, solver, detail).map_err(|e| {
        if e.is_input() {
            Failure::Input(format!("{}: {e}", path.display()))
        } else {
            Failure::Internal(format!("{}: the throw failed: {e}", path.display()))
        }
    })?;
    let an = analyse(model, arm, &th)
        .map_err(|e| Failure::Internal(format!("{}: {e}", path.display())))?;
    Ok((th, an))
}

/// The `--json` object: the throw, the run's settings, and the analyses at release.
pub fn throw_json(
    path: &Path,
    model: &Model,
    th: &Throw,
    at: &ReleaseSummary,
    method: Method,
    rtol: f64,
) -> Result<serde_json::Value, Failure> {
    let internal = |e: serde_json::Error| Failure::Internal(e.to_string());
    let mut v = serde_json::to_value(th).map_err(internal)?;
    let extra = serde_json::json!({
        "spec": path.display().to_string(),
        "method": format!("{method:?}"),
        "rtol": rtol,
        "joints": model.segments.iter().map(|s| s.joint.name.clone()).collect::<Vec<_>>(),
        "muscles": model.muscles.iter().map(|m| m.name.clone()).collect::<Vec<_>>(),
        "schedule": schedule_text(model),
        "muscle_work": at.muscle_work,
        "segments_at_release": at.segments,
        "endpoint_speeds": at.endpoint_speeds,
        "energy_gain_j": at.energy_gain_j,
        "viscous_work_j": at.viscous_work_j,
    });
    if let (Some(o), Some(e)) = (v.as_object_mut(), extra.as_object()) {
        o.extend(e.clone());
    }
    Ok(v)
}

/// The spec numbers of `--wrt PATH` as directions of the equations' parameters
/// ([`spec_number`]); every refusal at once, one per line.
pub fn wrt_numbers(
    path: &Path,
    spec: &ArmSpec,
    arm: &Arm,
    wrt: &[String],
) -> Result<Vec<SpecNumber>, Failure> {
    let (ok, refused): (Vec<_>, Vec<_>) = wrt
        .iter()
        .map(|p| spec_number(spec, path, arm, p.trim()))
        .partition(Result::is_ok);
    let refused: Vec<String> = refused
        .into_iter()
        .filter_map(Result::err)
        .map(|e| e.to_string())
        .collect();
    if !refused.is_empty() {
        return Err(Failure::Input(refused.join("\n")));
    }
    let numbers: Vec<SpecNumber> = ok.into_iter().filter_map(Result::ok).collect();
    for (k, n) in numbers.iter().enumerate() {
        if numbers[..k].iter().any(|o| o.path == n.path) {
            return Err(Failure::Input(format!("--wrt {}: given twice", n.path)));
        }
    }
    Ok(numbers)
}

/// The throw's gradient: d range / d time for every on and off time of the schedule, and
/// d range / d number for each of `wrt`.
pub fn throw_gradient(
    path: &Path,
    model: &Model,
    arm: &Arm,
    solver: &Rosenbrock,
    wrt: &[SpecNumber],
) -> Result<ThrowGradient, Failure> {
    simulate_with_gradient(
        model,
        arm.clone(),
        &model.schedule,
        solver,
        GradientSteps::Controlled,
        wrt,
    )
    .map_err(|e| {
        if e.is_input() {
            Failure::Input(format!("{}: {e}", path.display()))
        } else {
            Failure::Internal(format!(
                "{}: the differentiated throw failed: {e}",
                path.display()
            ))
        }
    })
}

/// The `--json` keys of a gradient: `"gradient"`, d range_m / d time (m/s) by the names of
/// experiment files (`SE.on_s`, `SF[1].off_s`), and d range_m / d number (m per the
/// number's unit) for each `--wrt PATH` by its path (`muscles.SE.mmax_nm`), `null` where
/// the range is not differentiable; `"gradient_not_differentiable"`, why, for those;
/// `"gradient_one_sided"`, the times whose derivative is to later times only (first
/// onsets at t = 0); `"limit_margins"`,
/// each Table M3 limit's smallest margin before release (`"margin"`, in its unit;
/// negative: passed), where (`"at_s"`) and its derivatives by the same keys
/// (`"gradient"`, unit per s); `"gradient_work"`, the differentiated solves' integrator
/// work.
pub fn gradient_json(g: &ThrowGradient) -> serde_json::Value {
    let mut values = serde_json::Map::new();
    let mut why = serde_json::Map::new();
    let mut one_sided = Vec::new();
    for t in &g.times {
        values.insert(t.name.clone(), serde_json::json!(t.d_range_m_per_s));
        if let Some(w) = t.why_not {
            why.insert(t.name.clone(), serde_json::json!(w));
        }
        if t.one_sided {
            one_sided.push(t.name.clone());
        }
    }
    for n in &g.wrt {
        values.insert(n.path.clone(), serde_json::json!(n.d_range));
        if n.d_range.is_none() {
            why.insert(
                n.path.clone(),
                serde_json::json!("the release moves to another sample within the tolerance"),
            );
        }
    }
    let keys: Vec<&str> = g
        .times
        .iter()
        .map(|t| t.name.as_str())
        .chain(g.wrt.iter().map(|n| n.path.as_str()))
        .collect();
    let margins: Vec<serde_json::Value> = g
        .margins
        .iter()
        .map(|m| {
            let gradient: serde_json::Map<String, serde_json::Value> = keys
                .iter()
                .zip(&m.gradient)
                .map(|(k, d)| (k.to_string(), serde_json::json!(d)))
                .collect();
            serde_json::json!({
                "limit": m.limit.to_string(),
                "unit": m.limit.unit(),
                "margin": m.margin,
                "at_s": m.at_s,
                "gradient": gradient,
            })
        })
        .collect();
    serde_json::json!({
        "gradient": values,
        "gradient_not_differentiable": why,
        "gradient_one_sided": one_sided,
        "limit_margins": margins,
        "gradient_solves": g.solves,
        "gradient_work": g.work,
    })
}

/// Each muscle's schedule in words: `SE from 0.200 s`, `SF 0.000-0.100 s`, `WE off`.
pub fn schedule_text(m: &Model) -> Vec<String> {
    m.muscles
        .iter()
        .enumerate()
        .map(|(k, mu)| {
            let acts: Vec<String> = m.schedule[k]
                .iter()
                .map(|a| match a.off_s {
                    Some(off) => format!("{:.3}-{:.3} s", a.on_s, off),
                    None => format!("from {:.3} s", a.on_s),
                })
                .collect();
            format!(
                "{} {}",
                mu.name,
                if acts.is_empty() {
                    "off".into()
                } else {
                    acts.join(", ")
                }
            )
        })
        .collect()
}
