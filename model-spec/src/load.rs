//! Reading a spec file: RON syntax and field errors located by file, line and column;
//! rule violations by field path. Nothing any input contains makes this panic.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::model::Model;
use crate::spec::ArmSpec;
use crate::validate::{validate, Violation};

/// Why a spec could not be loaded.
#[derive(Debug, Clone, PartialEq)]
pub enum SpecError {
    /// The file could not be read.
    Io { file: PathBuf, message: String },
    /// Not valid RON, or a field that is unknown, missing or of the wrong type.
    Parse {
        file: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// Well-formed, but breaks one or more rules.
    Invalid {
        file: PathBuf,
        violations: Vec<Violation>,
    },
    /// A `--set PATH=VALUE` override that names no number in the spec.
    Override { assignment: String, message: String },
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SpecError::Io { file, message } => write!(f, "{}: {message}", file.display()),
            SpecError::Parse {
                file,
                line,
                column,
                message,
            } => write!(f, "{}:{line}:{column}: {message}", file.display()),
            SpecError::Invalid { file, violations } => {
                let n = violations.len();
                write!(
                    f,
                    "{}: {n} error{} in the spec:",
                    file.display(),
                    if n == 1 { "" } else { "s" }
                )?;
                for v in violations {
                    write!(f, "\n  {v}")?;
                }
                Ok(())
            }
            SpecError::Override {
                assignment,
                message,
            } => write!(f, "--set {assignment}: {message}"),
        }
    }
}

impl std::error::Error for SpecError {}

fn ron_options() -> ron::Options {
    // `off_s: 0.1` rather than `off_s: Some(0.1)`: what a user would write.
    ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
}

/// Parse spec text; `file` is only used in messages.
pub fn parse_spec(text: &str, file: &Path) -> Result<ArmSpec, SpecError> {
    ron_options()
        .from_str::<ArmSpec>(text)
        .map_err(|e| SpecError::Parse {
            file: file.to_path_buf(),
            line: e.position.line,
            column: e.position.col,
            message: e.code.to_string(),
        })
}

/// Parse and validate spec text.
pub fn load_str(text: &str, file: &Path) -> Result<(ArmSpec, Model), SpecError> {
    let spec = parse_spec(text, file)?;
    let model = check(&spec, file)?;
    Ok((spec, model))
}

/// Read, parse and validate a spec file.
pub fn load_file(file: &Path) -> Result<(ArmSpec, Model), SpecError> {
    let text = std::fs::read_to_string(file).map_err(|e| SpecError::Io {
        file: file.to_path_buf(),
        message: e.to_string(),
    })?;
    load_str(&text, file)
}

/// Validate a spec already in memory (e.g. after overrides).
pub fn check(spec: &ArmSpec, file: &Path) -> Result<Model, SpecError> {
    validate(spec).map_err(|violations| SpecError::Invalid {
        file: file.to_path_buf(),
        violations,
    })
}

/// Write a spec back as RON (pretty, in field order).
pub fn to_ron(spec: &ArmSpec) -> String {
    let pretty = ron::ser::PrettyConfig::new()
        .depth_limit(4)
        .struct_names(false)
        .indentor("    ".to_string());
    ron_options()
        .to_string_pretty(spec, pretty)
        .expect("every spec type serialises")
}

/// Apply `PATH=VALUE`, e.g. `muscles.SE.mmax_nm=88` or `segments.forearm.mass_kg=1.4`.
///
/// A list element is named by its `name` field or by its index (`segments.1.mass_kg`);
/// only numbers and booleans can be set, and the result is not validated here (call
/// [`check`] after the last override, so all broken rules are reported together).
pub fn apply_override(spec: &mut ArmSpec, assignment: &str) -> Result<(), SpecError> {
    let err = |message: String| SpecError::Override {
        assignment: assignment.to_string(),
        message,
    };
    let (path, value) = assignment
        .split_once('=')
        .ok_or_else(|| err("expected PATH=VALUE".into()))?;
    let path = path.trim();
    let mut tree = serde_json::to_value(&*spec).map_err(|e| err(e.to_string()))?;
    let mut node = &mut tree;
    let mut walked = Vec::new();
    for key in path.split('.') {
        let here = if walked.is_empty() {
            "the spec".to_string()
        } else {
            walked.join(".")
        };
        node = match node {
            serde_json::Value::Object(fields) => {
                let known: Vec<String> = fields.keys().cloned().collect();
                fields.get_mut(key).ok_or_else(|| {
                    err(format!(
                        "{here} has no field `{key}` (fields: {})",
                        known.join(", ")
                    ))
                })?
            }
            serde_json::Value::Array(items) => {
                let names: Vec<String> = items
                    .iter()
                    .filter_map(|v| v.get("name").and_then(|n| n.as_str()).map(String::from))
                    .collect();
                let at = names
                    .iter()
                    .position(|n| n == key)
                    .or_else(|| key.parse::<usize>().ok().filter(|&i| i < items.len()));
                match at {
                    Some(i) => &mut items[i],
                    None => {
                        return Err(err(format!(
                            "{here} has no element `{key}` (names: {}; or an index below {})",
                            names.join(", "),
                            items.len()
                        )))
                    }
                }
            }
            _ => {
                return Err(err(format!(
                    "{here} is a value, not a group: `{key}` cannot follow it"
                )))
            }
        };
        walked.push(key.to_string());
    }
    let value = value.trim();
    *node = match node {
        serde_json::Value::Number(_) => {
            let x: f64 = value
                .parse()
                .map_err(|_| err(format!("`{value}` is not a number")))?;
            serde_json::Number::from_f64(x)
                .map(serde_json::Value::Number)
                .ok_or_else(|| err(format!("`{value}` is not a finite number")))?
        }
        serde_json::Value::Bool(_) => serde_json::Value::Bool(
            value
                .parse()
                .map_err(|_| err(format!("`{value}` is not true or false")))?,
        ),
        _ => return Err(err(format!("{path} is not a number or a boolean"))),
    };
    *spec = serde_json::from_value(tree).map_err(|e| err(e.to_string()))?;
    Ok(())
}
