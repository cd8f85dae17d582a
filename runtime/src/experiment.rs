//! Experiments as data: an experiment file (RON) names a base spec, overrides, a base
//! schedule and a grid over activation times and spec numbers; it expands into throws.
//!
//! ```ron
//! Experiment(
//!     name: "SHORT1",
//!     schedule: Some([(muscle: "SF", on_s: 0.0, off_s: 0.05)]),
//!     grid: [
//!         Range(var: "SE.on_s", from: 0.02, to: 0.34, step: 0.02),
//!         List(var: "WE.duration_s", values: [0.05, 0.1]),
//!         Zip([List(var: "SF.on_s", values: [0.0, 0.025]), List(var: "SF.off_s", values: [0.1, 0.125])]),
//!     ],
//! )
//! ```
//!
//! Variables: `MUSCLE.on_s`, `MUSCLE.off_s`, `MUSCLE.duration_s` (off = on + duration)
//! for a muscle's first activation, `MUSCLE[k].on_s` for its k-th (from 0);
//! `set:PATH` sets a spec number (as `--set PATH=VALUE`); `scale:PATH` multiplies it.
//! A grid is the Cartesian product of its axes, the first axis varying slowest (as the
//! thesis lists its batches); a `Zip` axis steps its lists together.

use std::path::{Path, PathBuf};

use model_spec::{ArmSpec, Model, ScheduleEntry};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    pub name: String,
    /// What the experiment reproduces or asks, for reports.
    #[serde(default)]
    pub description: String,
    /// A spec file, relative to the experiment file; default: the bundled arm.
    #[serde(default)]
    pub spec: Option<String>,
    /// Overrides applied to the spec first, as `--set PATH=VALUE`.
    #[serde(default)]
    pub set: Vec<String>,
    /// The base schedule, replacing the spec's whole schedule (a muscle not listed is
    /// never switched on). `None`: the spec's schedule.
    #[serde(default)]
    pub schedule: Option<Vec<ScheduleEntry>>,
    /// The axes of the grid.
    #[serde(default)]
    pub grid: Vec<Axis>,
    #[serde(default)]
    pub solver: SolverSpec,
    /// What the thesis reports for this experiment, to print beside the results.
    #[serde(default)]
    pub thesis: Option<ThesisReport>,
}

/// The thesis's own figures for an experiment (data, with where they come from).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThesisReport {
    /// Table or section, e.g. "Chapter 3, Stage I, Part 1".
    pub source: String,
    /// The best throw: its range (m) if given, and its inputs as (variable, value).
    #[serde(default)]
    pub best_range_m: Option<f64>,
    #[serde(default)]
    pub best_inputs: Vec<(String, f64)>,
    /// Ranges reported throw by throw, in grid order where given (m).
    #[serde(default)]
    pub ranges_m: Vec<f64>,
    #[serde(default)]
    pub unacceptable: Option<usize>,
    /// Smallest and largest acceptable range (m).
    #[serde(default)]
    pub acceptable_range_m: Option<(f64, f64)>,
    /// Anything else worth printing.
    #[serde(default)]
    pub note: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// rodas5p, rodas4, ros3p or rosenbrock23.
    pub method: String,
    /// Relative tolerance; the absolute one is rtol/100.
    pub rtol: f64,
}

impl Default for SolverSpec {
    fn default() -> Self {
        SolverSpec {
            method: "rodas5p".into(),
            rtol: 1e-6,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Axis {
    /// from, from + step, … up to `to` inclusive (within a millionth of a step).
    Range {
        var: String,
        from: f64,
        to: f64,
        step: f64,
    },
    List {
        var: String,
        values: Vec<f64>,
    },
    /// Lists stepped together (all of one length).
    Zip(Vec<Axis>),
}

/// One column of the grid: a variable and its values.
#[derive(Debug, Clone, PartialEq)]
struct Column {
    var: Variable,
    values: Vec<f64>,
}

/// What a grid variable changes.
#[derive(Debug, Clone, PartialEq)]
pub enum Variable {
    Onset { muscle: String, k: usize },
    Offset { muscle: String, k: usize },
    Duration { muscle: String, k: usize },
    Set(String),
    Scale(String),
}

impl Variable {
    pub fn parse(s: &str) -> Result<Variable, String> {
        if let Some(p) = s.strip_prefix("set:") {
            return Ok(Variable::Set(p.to_string()));
        }
        if let Some(p) = s.strip_prefix("scale:") {
            return Ok(Variable::Scale(p.to_string()));
        }
        let (who, field) = s.rsplit_once('.').ok_or_else(|| {
            format!("`{s}`: expected MUSCLE.on_s, MUSCLE.off_s, MUSCLE.duration_s, MUSCLE[k].on_s, set:PATH or scale:PATH")
        })?;
        let (muscle, k) = match who.split_once('[') {
            Some((m, rest)) => {
                let k = rest
                    .strip_suffix(']')
                    .and_then(|k| k.parse::<usize>().ok())
                    .ok_or_else(|| {
                        format!("`{s}`: bad activation index (write MUSCLE[k], k from 0)")
                    })?;
                (m.to_string(), k)
            }
            None => (who.to_string(), 0),
        };
        match field {
            "on_s" => Ok(Variable::Onset { muscle, k }),
            "off_s" => Ok(Variable::Offset { muscle, k }),
            "duration_s" => Ok(Variable::Duration { muscle, k }),
            _ => Err(format!(
                "`{s}`: a muscle's variable is on_s, off_s or duration_s"
            )),
        }
    }
}

/// An experiment ready to run: the base spec and the grid's columns.
#[derive(Debug, Clone)]
pub struct Plan {
    pub experiment: Experiment,
    pub spec_path: PathBuf,
    pub base: ArmSpec,
    /// Variable names as written, in column order.
    pub names: Vec<String>,
    columns: Vec<Vec<Column>>,
    sizes: Vec<usize>,
}

fn expand_axis(a: &Axis) -> Result<Vec<Column>, String> {
    match a {
        Axis::Range {
            var,
            from,
            to,
            step,
        } => {
            if !(step.is_finite() && *step > 0.0 && from.is_finite() && to.is_finite()) {
                return Err(format!(
                    "Range of `{var}`: from, to must be finite and step > 0"
                ));
            }
            if to < from {
                return Err(format!(
                    "Range of `{var}`: to = {to} is before from = {from}"
                ));
            }
            let n = ((to - from) / step + 1e-6).floor() as usize;
            // Values as from + k·step rounded to 1e-12, so that 0.02 + 3·0.02 prints as
            // 0.08 in every row, on every machine.
            let values = (0..=n)
                .map(|k| ((from + k as f64 * step) * 1e12).round() / 1e12)
                .collect();
            Ok(vec![Column {
                var: Variable::parse(var)?,
                values,
            }])
        }
        Axis::List { var, values } => {
            if values.is_empty() {
                return Err(format!("List of `{var}` is empty"));
            }
            if let Some(x) = values.iter().find(|x| !x.is_finite()) {
                return Err(format!("List of `{var}` holds {x}: values must be finite"));
            }
            Ok(vec![Column {
                var: Variable::parse(var)?,
                values: values.clone(),
            }])
        }
        Axis::Zip(axes) => {
            let mut cols = Vec::new();
            for a in axes {
                cols.extend(expand_axis(a)?);
            }
            if let Some(c) = cols.first() {
                let n = c.values.len();
                if let Some(bad) = cols.iter().find(|c| c.values.len() != n) {
                    return Err(format!(
                        "Zip: lists of different lengths ({n} and {})",
                        bad.values.len()
                    ));
                }
            } else {
                return Err("Zip of nothing".into());
            }
            Ok(cols)
        }
    }
}

fn var_name(v: &Variable) -> String {
    match v {
        Variable::Onset { muscle, k }
        | Variable::Offset { muscle, k }
        | Variable::Duration { muscle, k } => {
            let field = match v {
                Variable::Onset { .. } => "on_s",
                Variable::Offset { .. } => "off_s",
                _ => "duration_s",
            };
            if *k == 0 {
                format!("{muscle}.{field}")
            } else {
                format!("{muscle}[{k}].{field}")
            }
        }
        Variable::Set(p) => format!("set:{p}"),
        Variable::Scale(p) => format!("scale:{p}"),
    }
}

/// Why an experiment cannot run.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentError(pub String);

impl std::fmt::Display for ExperimentError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ExperimentError {}

/// Parse an experiment file's text; `file` names it in messages (with line and column).
pub fn parse_experiment(text: &str, file: &Path) -> Result<Experiment, ExperimentError> {
    ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
        .from_str::<Experiment>(text)
        .map_err(|e| {
            ExperimentError(format!(
                "{}:{}:{}: {}",
                file.display(),
                e.position.line,
                e.position.col,
                e.code
            ))
        })
}

impl Plan {
    /// Resolve an experiment: load its spec (relative to `dir`, the experiment file's
    /// folder), apply its overrides and check that every grid variable names something.
    pub fn new(experiment: Experiment, dir: &Path) -> Result<Plan, ExperimentError> {
        let (spec_path, mut base) = match &experiment.spec {
            Some(p) => {
                let path = dir.join(p);
                let (s, _) =
                    model_spec::load_file(&path).map_err(|e| ExperimentError(e.to_string()))?;
                (path, s)
            }
            None => {
                let path = PathBuf::from(model_spec::BUNDLED_ARM_PATH);
                let (s, _) = model_spec::load_str(model_spec::BUNDLED_ARM, &path)
                    .map_err(|e| ExperimentError(e.to_string()))?;
                (path, s)
            }
        };
        let err = |m: String| ExperimentError(format!("experiment {:?}: {m}", experiment.name));
        for s in &experiment.set {
            model_spec::apply_override(&mut base, s).map_err(|e| err(e.to_string()))?;
        }
        if let Some(s) = &experiment.schedule {
            base.schedule = s.clone();
        }
        model_spec::check(&base, &spec_path).map_err(|e| err(e.to_string()))?;
        let mut columns = Vec::new();
        let mut names = Vec::new();
        let mut sizes = Vec::new();
        for a in &experiment.grid {
            let cols = expand_axis(a).map_err(err)?;
            sizes.push(cols[0].values.len());
            for c in &cols {
                match &c.var {
                    Variable::Onset { muscle, .. }
                    | Variable::Offset { muscle, .. }
                    | Variable::Duration { muscle, .. } => {
                        if !base.muscles.iter().any(|m| &m.name == muscle) {
                            return Err(err(format!(
                                "grid variable {}: no muscle named {muscle:?}",
                                var_name(&c.var)
                            )));
                        }
                    }
                    Variable::Set(p) | Variable::Scale(p) => {
                        let mut probe = base.clone();
                        model_spec::apply_override(&mut probe, &format!("{p}=1"))
                            .map_err(|e| err(format!("grid variable {}: {e}", var_name(&c.var))))?;
                    }
                }
                names.push(var_name(&c.var));
            }
            columns.push(cols);
        }
        Ok(Plan {
            experiment,
            spec_path,
            base,
            names,
            columns,
            sizes,
        })
    }

    /// Number of throws.
    pub fn len(&self) -> usize {
        self.sizes.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The grid values of throw `index`, in column order (first axis slowest).
    pub fn values(&self, index: usize) -> Vec<f64> {
        let mut digits = vec![0; self.sizes.len()];
        let mut rest = index;
        for (d, &size) in digits.iter_mut().zip(&self.sizes).rev() {
            *d = rest % size;
            rest /= size;
        }
        let mut out = Vec::with_capacity(self.names.len());
        for (cols, &d) in self.columns.iter().zip(&digits) {
            out.extend(cols.iter().map(|c| c.values[d]));
        }
        out
    }

    /// The validated model of throw `index`, or why its inputs break a rule.
    pub fn model(&self, index: usize) -> Result<Model, String> {
        let values = self.values(index);
        let mut spec = self.base.clone();
        let vars = self.columns.iter().flatten().map(|c| &c.var);
        // Onsets first, so that a duration counts from the throw's own onset.
        let mut ordered: Vec<(&Variable, f64)> = vars.zip(values).collect();
        ordered.sort_by_key(|(v, _)| match v {
            Variable::Set(_) | Variable::Scale(_) => 0,
            Variable::Onset { .. } => 1,
            _ => 2,
        });
        for (var, x) in ordered {
            match var {
                Variable::Set(p) => model_spec::apply_override(&mut spec, &format!("{p}={x}"))
                    .map_err(|e| e.to_string())?,
                Variable::Scale(p) => {
                    let current = model_spec::get_number(&spec, p)?;
                    model_spec::apply_override(&mut spec, &format!("{p}={}", current * x))
                        .map_err(|e| e.to_string())?
                }
                Variable::Onset { muscle, k } => entry(&mut spec, muscle, *k)?.on_s = x,
                Variable::Offset { muscle, k } => entry(&mut spec, muscle, *k)?.off_s = Some(x),
                Variable::Duration { muscle, k } => {
                    let e = entry(&mut spec, muscle, *k)?;
                    e.off_s = Some(e.on_s + x);
                }
            }
        }
        model_spec::check(&spec, &self.spec_path).map_err(|e| e.to_string())
    }
}

/// The k-th activation of a muscle in the spec's schedule (created, on at 0, if it is
/// the next one).
fn entry<'a>(
    spec: &'a mut ArmSpec,
    muscle: &str,
    k: usize,
) -> Result<&'a mut ScheduleEntry, String> {
    let positions: Vec<usize> = spec
        .schedule
        .iter()
        .enumerate()
        .filter(|(_, e)| e.muscle == muscle)
        .map(|(i, _)| i)
        .collect();
    let i = match positions.get(k) {
        Some(&i) => i,
        None if k == positions.len() => {
            spec.schedule.push(ScheduleEntry {
                muscle: muscle.to_string(),
                on_s: 0.0,
                off_s: None,
            });
            spec.schedule.len() - 1
        }
        None => {
            return Err(format!(
                "{muscle}[{k}]: the muscle has {} activation(s); index them in order",
                positions.len()
            ))
        }
    };
    Ok(&mut spec.schedule[i])
}
