//! `throwsim._core`: the native module of the Python package. Every function calls the
//! code the `throwsim` command calls ([`frontend`] and [`runtime`]), and nothing here
//! simulates, judges or checks anything itself: it converts Python values into the
//! command line's arguments, the results into NumPy arrays and dictionaries, and each
//! [`Failure`] into `ValueError` (bad input, the command's exit code 2) or `RuntimeError`
//! (a failure inside, exit code 1), with the command's message.
//!
//! The public API, with its documentation, is `python/throwsim/__init__.py`; this
//! module's own is `python/throwsim/_core.pyi`.

use std::path::PathBuf;

use frontend::batch::{rows, run_experiment as run_batch, summary_text, table_plan, BatchRequest};
use frontend::failure::Failure;
use frontend::inputs::{
    apply_overrides, check_kept_samples, check_threads, compiled_arm, load, parse_method, solver,
};
use frontend::throw::{
    gradient_json, simulate_throw, throw_gradient, throw_json, wrt_numbers, MAX_PER_INTERVAL,
};
use model_spec::{ArmSpec, Model};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use runtime::model::generated::arm::{Arm as CompiledArm, STRUCTURE};
use runtime::study::batch::{prepare, Outcome, Progress, RESULT_COLUMNS};
use runtime::study::experiment::SolverSpec;

/// A failure as the Python exception of its kind, with the command's message.
fn py_err(f: Failure) -> PyErr {
    match f {
        Failure::Input(m) => PyValueError::new_err(m),
        Failure::Internal(m) => PyRuntimeError::new_err(m),
    }
}

/// The compiled equations for `model`; a spec of another structure gets the command's
/// message and how to rebuild the Python package for it.
fn compiled(model: &Model) -> PyResult<CompiledArm> {
    compiled_arm(model).map_err(|f| {
        PyValueError::new_err(format!(
            "{f}\nFor the Python package, rebuild it from the throwsim repository: THROWSIM_SPEC=<path to the spec> pip install . (a relative path is taken from the repository)"
        ))
    })
}

/// One `--muscle`: as written (`"SF=0:0.1"`) or as (name, on, off).
#[derive(FromPyObject)]
enum MuscleArg {
    Text(String),
    Times(String, f64, Option<f64>),
}

impl MuscleArg {
    /// The `--muscle` argument: times written as Rust writes them, which reads back
    /// exactly.
    fn arg(&self) -> String {
        match self {
            MuscleArg::Text(s) => s.clone(),
            MuscleArg::Times(name, on, None) => format!("{name}={on}"),
            MuscleArg::Times(name, on, Some(off)) => format!("{name}={on}:{off}"),
        }
    }
}

/// A `--set` value: a boolean before a number, since Python's `True` is also `1`.
#[derive(FromPyObject)]
enum SetValue {
    Bool(bool),
    Number(f64),
    Text(String),
}

/// One `--set`: as written (`"muscles.SE.mmax_nm=88"`) or as (path, value).
#[derive(FromPyObject)]
enum SetArg {
    Text(String),
    Pair(String, SetValue),
}

impl SetArg {
    fn arg(&self) -> String {
        match self {
            SetArg::Text(s) => s.clone(),
            SetArg::Pair(path, SetValue::Bool(b)) => format!("{path}={b}"),
            SetArg::Pair(path, SetValue::Number(x)) => format!("{path}={x}"),
            SetArg::Pair(path, SetValue::Text(s)) => format!("{path}={s}"),
        }
    }
}

/// The spec and the model of a throw: the arm's spec with the `--set` and `--muscle`
/// arguments applied and validated.
fn changed(arm: &Arm, muscles: &[MuscleArg], sets: &[SetArg]) -> PyResult<(ArmSpec, Model)> {
    let muscles: Vec<String> = muscles.iter().map(MuscleArg::arg).collect();
    let sets: Vec<String> = sets.iter().map(SetArg::arg).collect();
    apply_overrides(&arm.path, arm.spec.clone(), &muscles, &sets).map_err(py_err)
}

/// The arm a spec describes, with the equations compiled into the package.
#[pyclass(frozen, module = "throwsim._core")]
struct Arm {
    path: PathBuf,
    spec: ArmSpec,
    model: Model,
}

#[pymethods]
impl Arm {
    #[new]
    #[pyo3(signature = (spec=None))]
    fn new(spec: Option<PathBuf>) -> PyResult<Self> {
        let (path, spec, model) = load(spec.as_deref()).map_err(py_err)?;
        compiled(&model)?;
        Ok(Arm { path, spec, model })
    }

    /// The spec as the command names it: the file, or "built-in model-spec/arm.ron".
    #[getter]
    fn spec(&self) -> String {
        self.path.display().to_string()
    }

    #[getter]
    fn name(&self) -> String {
        self.model.name.clone()
    }

    #[getter]
    fn joints(&self) -> Vec<String> {
        self.model
            .segments
            .iter()
            .map(|s| s.joint.name.clone())
            .collect()
    }

    #[getter]
    fn muscles(&self) -> Vec<String> {
        self.model.muscles.iter().map(|m| m.name.clone()).collect()
    }

    /// One throw, as `throwsim throw --json` simulates it (with `--gradient` when
    /// `gradient`): the JSON text, the trajectory's arrays and the table of every
    /// analysis.
    #[pyo3(signature = (muscles, sets, method, rtol, per_interval, gradient=false, wrt=Vec::new()))]
    #[allow(clippy::too_many_arguments)]
    fn throw<'py>(
        &self,
        py: Python<'py>,
        muscles: Vec<MuscleArg>,
        sets: Vec<SetArg>,
        method: &str,
        rtol: f64,
        per_interval: u32,
        gradient: bool,
        wrt: Vec<String>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if !(1..=MAX_PER_INTERVAL).contains(&per_interval) {
            return Err(PyValueError::new_err(format!(
                "per_interval={per_interval}: must be from 1 to {MAX_PER_INTERVAL} (samples per release interval)"
            )));
        }
        // As `throwsim throw` checks them, in its order.
        let (spec, model) = changed(self, &muscles, &sets)?;
        let method = parse_method(method).map_err(py_err)?;
        let solver = solver(method, rtol).map_err(py_err)?;
        let arm = compiled(&model)?;
        check_kept_samples(&model, per_interval, "--per-interval").map_err(py_err)?;
        let wrt = wrt_numbers(&self.path, &spec, &arm, &wrt).map_err(py_err)?;
        let path = &self.path;
        let (th, an, json) = py
            .detach(|| {
                let (th, an) = simulate_throw(path, &model, &arm, &solver, per_interval)?;
                let mut json = throw_json(path, &model, &th, &an.at_release(), method, rtol)?;
                if gradient || !wrt.is_empty() {
                    let g = throw_gradient(path, &model, &arm, &solver, &wrt)?;
                    if let (Some(o), Some(e)) =
                        (json.as_object_mut(), gradient_json(&g).as_object())
                    {
                        o.extend(e.clone());
                    }
                }
                Ok((th, an, json.to_string()))
            })
            .map_err(py_err)?;
        drop(th);
        let n = an.times_s.len();
        let d = PyDict::new(py);
        d.set_item("json", json)?;
        d.set_item("time_s", an.times_s.clone().into_pyarray(py))?;
        // (samples × k) arrays from k series, or from series of points (x, y).
        let matrix = |cols: Vec<&Vec<f64>>| -> Array2<f64> {
            Array2::from_shape_fn((n, cols.len()), |(i, j)| cols[j][i])
        };
        let points =
            |p: &[[f64; 2]]| -> Array2<f64> { Array2::from_shape_fn((n, 2), |(i, j)| p[i][j]) };
        d.set_item(
            "joint_angle_rad",
            matrix(an.joints.iter().map(|j| &j.angle_rad).collect()).into_pyarray(py),
        )?;
        d.set_item(
            "joint_velocity_rad_s",
            matrix(an.joints.iter().map(|j| &j.velocity_rad_s).collect()).into_pyarray(py),
        )?;
        d.set_item(
            "muscle_torque_nm",
            matrix(an.muscles.iter().map(|m| &m.torque_nm).collect()).into_pyarray(py),
        )?;
        d.set_item(
            "activation",
            matrix(an.muscles.iter().map(|m| &m.activation).collect()).into_pyarray(py),
        )?;
        let ball = an
            .endpoints
            .iter()
            .find(|e| e.name == "ball")
            .ok_or_else(|| PyRuntimeError::new_err("the analysis has no ball"))?;
        d.set_item("ball_position_m", points(&ball.position_m).into_pyarray(py))?;
        d.set_item(
            "ball_velocity_m_s",
            points(&ball.velocity_m_s).into_pyarray(py),
        )?;
        d.set_item("release_sample", an.release_sample)?;
        let header = an.csv_header();
        let width = header.len();
        let mut table = Vec::with_capacity(n * width);
        for k in 0..n {
            table.extend(an.csv_row(k));
        }
        let table = Array2::from_shape_vec((n, width), table)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        d.set_item("table_columns", header)?;
        d.set_item("table", table.into_pyarray(py))?;
        Ok(d)
    }

    /// The rows a batch computes for a table of inputs, as arrays in row order.
    #[pyo3(signature = (columns, values, muscles, sets, method, rtol, threads))]
    #[allow(clippy::too_many_arguments)]
    fn batch<'py>(
        &self,
        py: Python<'py>,
        columns: Vec<String>,
        values: PyReadonlyArray2<'py, f64>,
        muscles: Vec<MuscleArg>,
        sets: Vec<SetArg>,
        method: &str,
        rtol: f64,
        threads: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let threads = check_threads(threads)
            .map_err(|e| PyValueError::new_err(format!("threads={threads}: {e}")))?;
        let view = values.as_array();
        if view.ncols() != columns.len() {
            return Err(PyValueError::new_err(format!(
                "values has {} columns, and {} columns are named",
                view.ncols(),
                columns.len()
            )));
        }
        let table: Vec<f64> = view.iter().copied().collect();
        let (spec, _) = changed(self, &muscles, &sets)?;
        // The same arguments and messages as a throw's.
        solver(parse_method(method).map_err(py_err)?, rtol).map_err(py_err)?;
        let solver_spec = SolverSpec {
            method: method.to_string(),
            rtol,
        };
        let plan = table_plan("Arm.batch", &self.path, spec, &columns, &table, solver_spec)
            .map_err(py_err)?;
        let solver = prepare(&plan).map_err(|e| py_err(e.into()))?;
        let rows = py
            .detach(|| rows(&plan, &solver, threads))
            .map_err(py_err)?;

        let n = rows.len();
        let k = columns.len();
        let mut index = Vec::with_capacity(n);
        let mut inputs = Vec::with_capacity(n * k);
        let mut status = Vec::with_capacity(n);
        let mut float_cols: [Vec<f64>; 4] = Default::default();
        let mut acceptable = Vec::with_capacity(n);
        let mut first_violation = Vec::with_capacity(n);
        let mut int_cols: [Vec<i64>; 4] = Default::default();
        let mut failure = Vec::with_capacity(n);
        let mut release_at_end = Vec::with_capacity(n);
        for r in &rows {
            index.push(r.index as i64);
            inputs.extend_from_slice(&r.values);
            match &r.outcome {
                Outcome::Done {
                    release_time_s,
                    range_m,
                    release_speed_m_s,
                    release_angle_deg,
                    acceptable: ok,
                    first_violation: v,
                    work,
                    release_at_end: at_end,
                } => {
                    status.push("ok".to_string());
                    let floats = [
                        *release_time_s,
                        *range_m,
                        *release_speed_m_s,
                        *release_angle_deg,
                    ];
                    let ints = [
                        work.steps_accepted,
                        work.steps_rejected,
                        work.rhs_evals,
                        work.jacobian_evals,
                    ];
                    for (c, x) in float_cols.iter_mut().zip(floats) {
                        c.push(x);
                    }
                    for (c, x) in int_cols.iter_mut().zip(ints) {
                        c.push(x as i64);
                    }
                    acceptable.push(*ok);
                    first_violation.push(v.clone());
                    failure.push(String::new());
                    release_at_end.push(*at_end);
                }
                Outcome::Failed(why) => {
                    status.push("failed".to_string());
                    float_cols.iter_mut().for_each(|c| c.push(f64::NAN));
                    int_cols.iter_mut().for_each(|c| c.push(-1));
                    acceptable.push(false);
                    first_violation.push(String::new());
                    failure.push(why.clone());
                    release_at_end.push(false);
                }
            }
        }
        let d = PyDict::new(py);
        d.set_item("columns", plan.names.clone())?;
        d.set_item("index", index.into_pyarray(py))?;
        let inputs = Array2::from_shape_vec((n, k), inputs)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        d.set_item("values", inputs.into_pyarray(py))?;
        d.set_item("status", status)?;
        let [release_time_s, range_m, release_speed_m_s, release_angle_deg] = float_cols;
        d.set_item("release_time_s", release_time_s.into_pyarray(py))?;
        d.set_item("range_m", range_m.into_pyarray(py))?;
        d.set_item("release_speed_m_s", release_speed_m_s.into_pyarray(py))?;
        d.set_item("release_angle_deg", release_angle_deg.into_pyarray(py))?;
        d.set_item("acceptable", acceptable.into_pyarray(py))?;
        d.set_item("first_violation", first_violation)?;
        let [steps_accepted, steps_rejected, rhs_evals, jacobian_evals] = int_cols;
        d.set_item("steps_accepted", steps_accepted.into_pyarray(py))?;
        d.set_item("steps_rejected", steps_rejected.into_pyarray(py))?;
        d.set_item("rhs_evals", rhs_evals.into_pyarray(py))?;
        d.set_item("jacobian_evals", jacobian_evals.into_pyarray(py))?;
        d.set_item("failure", failure)?;
        d.set_item("release_at_end", release_at_end.into_pyarray(py))?;
        Ok(d)
    }
}

/// `throwsim batch EXPERIMENT [--shard K/N] [--out OUT] [--threads N]`, quiet unless
/// `progress`: the run's counts, best throw and the summary the command prints.
#[pyfunction]
#[pyo3(signature = (path, shard=None, out=None, threads=0, progress=false, allow_large=false))]
fn run_experiment<'py>(
    py: Python<'py>,
    path: PathBuf,
    shard: Option<String>,
    out: Option<PathBuf>,
    threads: usize,
    progress: bool,
    allow_large: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let threads = check_threads(threads)
        .map_err(|e| PyValueError::new_err(format!("threads={threads}: {e}")))?;
    let request = BatchRequest {
        experiment: &path,
        out: out.as_deref(),
        threads,
        shard: shard.as_deref(),
        progress: if progress {
            Progress::Lines
        } else {
            Progress::Quiet
        },
        allow_large,
    };
    let mut notes: Vec<String> = Vec::new();
    let done = py
        .detach(|| run_batch(&request, &mut |s| notes.push(s.to_string())))
        .map_err(py_err)?;
    let s = &done.summary;
    let d = PyDict::new(py);
    d.set_item("experiment", done.plan.experiment.name.clone())?;
    d.set_item("out", done.out.display().to_string())?;
    d.set_item("columns", done.plan.names.clone())?;
    d.set_item("total", s.total)?;
    d.set_item("acceptable", s.acceptable)?;
    d.set_item("unacceptable", s.unacceptable)?;
    d.set_item("failed", s.failed)?;
    d.set_item("resumed", s.resumed)?;
    d.set_item("elapsed_s", s.elapsed.as_secs_f64())?;
    match &s.best {
        Some((index, values, range_m, release_time_s)) => {
            let best = PyDict::new(py);
            best.set_item("index", index)?;
            best.set_item("values", values.clone())?;
            best.set_item("range_m", range_m)?;
            best.set_item("release_time_s", release_time_s)?;
            d.set_item("best", best)?;
        }
        None => d.set_item("best", py.None())?,
    }
    d.set_item("notes", notes)?;
    d.set_item("text", summary_text(&done.plan, s, &done.out))?;
    Ok(d)
}

/// `throwsim merge EXPERIMENT SHARDS... --out OUT`: the number of throws merged.
#[pyfunction]
fn merge(py: Python<'_>, path: PathBuf, shards: Vec<PathBuf>, out: PathBuf) -> PyResult<usize> {
    py.detach(|| frontend::batch::merge(&path, &shards, &out))
        .map_err(py_err)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // A forced instruction-set level (THROWSIM_ISA) that is not one, or that this CPU
    // lacks, fails the import, as it fails the CLI, rather than being ignored.
    lanes::Isa::from_env().map_err(|e| PyValueError::new_err(e.to_string()))?;
    m.add("ISA", lanes::Isa::current().name())?;
    m.add_class::<Arm>()?;
    m.add_function(wrap_pyfunction!(run_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add("THROW_RTOL", frontend::throw::DEFAULT_RTOL)?;
    m.add("BATCH_RTOL", SolverSpec::default().rtol)?;
    m.add("BATCH_METHOD", SolverSpec::default().method)?;
    m.add("PER_INTERVAL", frontend::throw::DEFAULT_PER_INTERVAL)?;
    m.add("MAX_PER_INTERVAL", MAX_PER_INTERVAL)?;
    m.add("MAX_THREADS", frontend::inputs::MAX_THREADS)?;
    m.add("RESULT_COLUMNS", RESULT_COLUMNS.to_vec())?;
    m.add("COMPILED_STRUCTURE", STRUCTURE)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
