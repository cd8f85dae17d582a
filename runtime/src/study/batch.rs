//! Running an experiment's throws: in parallel, streamed to CSV in grid order, resumable
//! after an interruption, splittable into shards.
//!
//! Rows are computed in chunks on all threads and written in index order after each
//! chunk, so the file is the same whatever the thread count, and a killed run leaves
//! only whole rows behind (plus at most one partial line, which a rerun detects and
//! redoes). A rerun with the same command reads what is there and continues.
//!
//! For tests only: the environment variable `THROWSIM_BATCH_CHUNK=N` (N ≥ 1) makes
//! [`run`] write every N throws instead of its usual chunk (16 lane-fulls per thread), so
//! that a test can kill a small batch between two writes for certain
//! (tests/batch_kill.rs). The rows written do not depend on it; unset, empty or not a
//! positive integer, it changes nothing.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rayon::prelude::*;
use rosenbrock::Rosenbrock;

use crate::model::generated::arm::Arm;
use crate::simulate::throw::{simulate, Detail};
use crate::study::experiment::{solver_of, InputsError, Plan};

/// The columns after the grid's variables.
pub const RESULT_COLUMNS: [&str; 13] = [
    "status",
    "release_time_s",
    "range_m",
    "release_speed_m_s",
    "release_angle_deg",
    "acceptable",
    "first_violation",
    "steps_accepted",
    "steps_rejected",
    "rhs_evals",
    "jacobian_evals",
    "failure",
    "release_at_end",
];

/// What one throw of a batch gave, as one CSV row.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub index: usize,
    pub values: Vec<f64>,
    pub outcome: Outcome,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Done {
        release_time_s: f64,
        range_m: f64,
        release_speed_m_s: f64,
        release_angle_deg: f64,
        acceptable: bool,
        first_violation: String,
        work: crate::simulate::throw::Work,
        release_at_end: bool,
    },
    /// The inputs break a rule of the spec, or the integration failed.
    Failed(String),
}

/// CSV field: quoted when it holds a separator, a quote or a newline.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace(['\n', '\r'], " "))
    } else {
        s.to_string()
    }
}

impl Row {
    pub fn to_csv(&self) -> String {
        let mut f: Vec<String> = vec![self.index.to_string()];
        f.extend(self.values.iter().map(|v| v.to_string()));
        match &self.outcome {
            Outcome::Done {
                release_time_s,
                range_m,
                release_speed_m_s,
                release_angle_deg,
                acceptable,
                first_violation,
                work,
                release_at_end,
            } => f.extend([
                "ok".to_string(),
                release_time_s.to_string(),
                range_m.to_string(),
                release_speed_m_s.to_string(),
                release_angle_deg.to_string(),
                acceptable.to_string(),
                field(first_violation),
                work.steps_accepted.to_string(),
                work.steps_rejected.to_string(),
                work.rhs_evals.to_string(),
                work.jacobian_evals.to_string(),
                String::new(),
                release_at_end.to_string(),
            ]),
            Outcome::Failed(why) => {
                f.push("failed".into());
                f.extend(std::iter::repeat_n(String::new(), 10));
                f.push(field(why));
                f.push(String::new());
            }
        }
        f.join(",") + "\n"
    }
}

/// The header line of a plan's CSV.
pub fn header(plan: &Plan) -> String {
    let mut h = vec!["index".to_string()];
    h.extend(plan.names.iter().map(|n| field(n)));
    h.extend(RESULT_COLUMNS.iter().map(|s| s.to_string()));
    h.join(",") + "\n"
}

/// The grid variables of a batch CSV, from its header line (as [`header`] wrote it);
/// `None` when the line is not a batch header. For readers of a finished batch (the
/// browser report), which have the CSV but not necessarily the experiment.
pub fn parse_header(line: &str) -> Option<Vec<String>> {
    let f = split_csv(line);
    let width = f.len().checked_sub(1 + RESULT_COLUMNS.len())?;
    let results = &f[1 + width..];
    if f[0] != "index" || results.iter().zip(RESULT_COLUMNS).any(|(a, b)| a != b) {
        return None;
    }
    Some(f[1..=width].to_vec())
}

/// What a run of `plan` needs, checked before any file is touched: the solver it names,
/// and compiled equations of its spec's structure (a spec of another structure would
/// make every row fail at t = 0; it needs a rebuild, and is refused here as `throwsim
/// throw` refuses it).
pub fn prepare(plan: &Plan) -> Result<Rosenbrock, BatchError> {
    let solver = solver_of(&plan.experiment).map_err(|e| BatchError::input(e.to_string()))?;
    let model = model_spec::check(&plan.base, &plan.spec_path)
        .map_err(|e| BatchError::input(e.to_string()))?;
    Arm::from_model(&model)
        .map_err(|e| BatchError::input(format!("{}: {e}", plan.spec_path.display())))?;
    Ok(solver)
}

/// Seconds `threads` threads would take for the throws `range` of a plan, from 16 throws
/// spread over it, timed on this thread in SIMD lanes as a run integrates them.
pub fn estimate_seconds(
    plan: &Plan,
    solver: &Rosenbrock,
    range: std::ops::Range<usize>,
    threads: usize,
) -> f64 {
    const PROBES: usize = 16;
    if range.is_empty() {
        return 0.0;
    }
    let picks: Vec<usize> = (0..PROBES.min(range.len()))
        .map(|j| range.start + j * range.len() / PROBES.min(range.len()))
        .collect();
    let started = Instant::now();
    let models: Vec<model_spec::Model> = picks.iter().filter_map(|&i| plan.model(i).ok()).collect();
    let refs: Vec<&model_spec::Model> = models.iter().collect();
    let _ = crate::simulate::lanes::simulate_many(&refs, solver);
    let each = started.elapsed().as_secs_f64() / picks.len() as f64;
    each * range.len() as f64 / threads.max(1) as f64
}

/// A duration for a person: seconds, minutes, hours or days.
pub fn human_duration(secs: f64) -> String {
    if !secs.is_finite() {
        "forever".into()
    } else if secs < 90.0 {
        format!("{secs:.0} s")
    } else if secs < 90.0 * 60.0 {
        format!("{:.0} min", secs / 60.0)
    } else if secs < 48.0 * 3600.0 {
        format!("{:.1} h", secs / 3600.0)
    } else {
        format!("{:.1} days", secs / 86400.0)
    }
}

/// Simulate throw `index` of a plan on its own (scalar integrator). Never panics on bad
/// inputs: they come back as a failed row. [`run_range`] gives the same rows for many.
pub fn run_one(plan: &Plan, solver: &Rosenbrock, index: usize) -> Row {
    let values = plan.values(index);
    let outcome = match plan.model(index) {
        Err(e) => Outcome::Failed(format!("invalid inputs: {e}")),
        Ok(model) => match Arm::from_model(&model) {
            Err(e) => Outcome::Failed(e.to_string()),
            Ok(arm) => outcome_of(simulate(
                &model,
                arm,
                &model.schedule,
                solver,
                Detail::Summary,
            )),
        },
    };
    Row {
        index,
        values,
        outcome,
    }
}

/// The rows of throws `range` of a plan, integrated [`crate::simulate::lanes::LANES`] at a
/// time in SIMD lanes ([`crate::simulate::lanes::simulate_many`]); row for row what
/// [`run_one`] gives.
pub fn run_range(plan: &Plan, solver: &Rosenbrock, range: std::ops::Range<usize>) -> Vec<Row> {
    let models: Vec<Result<model_spec::Model, InputsError>> =
        range.clone().map(|i| plan.model(i)).collect();
    let valid: Vec<&model_spec::Model> = models.iter().flatten().collect();
    let mut throws = crate::simulate::lanes::simulate_many(&valid, solver).into_iter();
    range
        .zip(&models)
        .map(|(index, model)| Row {
            index,
            values: plan.values(index),
            outcome: match model {
                Err(e) => Outcome::Failed(format!("invalid inputs: {e}")),
                Ok(_) => outcome_of(throws.next().expect("one result per valid model")),
            },
        })
        .collect()
}

fn outcome_of(
    throw: Result<crate::simulate::throw::Throw, crate::simulate::throw::ThrowError>,
) -> Outcome {
    match throw {
        Err(e) => Outcome::Failed(e.to_string()),
        Ok(th) => Outcome::Done {
            release_time_s: th.release_time_s,
            range_m: th.range_m,
            release_speed_m_s: th.release_speed_m_s,
            release_angle_deg: th.release_angle_deg,
            acceptable: th.acceptable,
            first_violation: th
                .violations
                .first()
                .map(|v| v.to_string())
                .unwrap_or_default(),
            work: th.work,
            release_at_end: th.release_at_end,
        },
    }
}

/// Part `k` of `n` (0-based) of a batch: a contiguous block of indices.
pub fn shard_range(len: usize, k: usize, n: usize) -> std::ops::Range<usize> {
    // In 128 bits: k · len overflows 64 for a large grid split many ways.
    let at = |k: usize| (k as u128 * len as u128 / n as u128) as usize;
    at(k)..at(k + 1)
}

/// Options of one run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// 0: all cores.
    pub threads: usize,
    /// `(k, n)`: run only shard k of n.
    pub shard: Option<(usize, usize)>,
    pub progress: Progress,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// A line redrawn in place (a terminal).
    Bar,
    /// A plain line every few seconds (a log).
    Lines,
    Quiet,
}

/// Counts and the best throw of a finished (part of a) batch.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    pub total: usize,
    pub acceptable: usize,
    pub unacceptable: usize,
    pub failed: usize,
    /// Already in the file when this run started.
    pub resumed: usize,
    pub best: Option<(usize, Vec<f64>, f64, f64)>,
    pub elapsed: Duration,
}

impl Summary {
    fn add(&mut self, index: usize, values: &[f64], outcome: &Outcome) {
        self.total += 1;
        match outcome {
            Outcome::Failed(_) => self.failed += 1,
            Outcome::Done {
                acceptable: false, ..
            } => self.unacceptable += 1,
            Outcome::Done {
                acceptable: true,
                range_m,
                release_time_s,
                ..
            } => {
                self.acceptable += 1;
                // Ties go to the lower index, so the best does not depend on chunking.
                if self.best.as_ref().is_none_or(|b| *range_m > b.2) {
                    self.best = Some((index, values.to_vec(), *range_m, *release_time_s));
                }
            }
        }
    }
}

/// Whose a batch's failure is, which decides the exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The experiment, the arguments or the files they name (a file of another batch, a
    /// shard that does not fit, an output that cannot be created): fix the input.
    Input,
    /// Something failed once the files were open (a write or a read failing mid-run: a
    /// full disk, an I/O error) or threads could not start: not the input's fault.
    Internal,
}

/// Why a batch could not run, resume or merge.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchError {
    pub kind: ErrorKind,
    pub message: String,
}

impl BatchError {
    pub fn input(message: impl Into<String>) -> BatchError {
        BatchError {
            kind: ErrorKind::Input,
            message: message.into(),
        }
    }

    pub fn internal(message: impl Into<String>) -> BatchError {
        BatchError {
            kind: ErrorKind::Internal,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for BatchError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for BatchError {}

/// A file that cannot be opened or created: the path is the input's.
fn unopenable(path: &Path, e: std::io::Error) -> BatchError {
    BatchError::input(format!("{}: {e}", path.display()))
}

/// The folder of an output that cannot be created (a regular file is in the way, or it
/// may not be written): the path is the input's.
fn folder_unusable(dir: &Path, out: &Path, e: std::io::Error) -> BatchError {
    BatchError::input(format!(
        "{}: cannot create the folder of {}: {e}",
        dir.display(),
        out.display()
    ))
}

/// A read or write that failed on an open file.
fn io_failed(path: &Path, e: std::io::Error) -> BatchError {
    BatchError::internal(format!("{}: {e}", path.display()))
}

/// Longest line read from a batch file (bytes): a row is well under a kilobyte, so a
/// longer "line" is no row (and is not read whole into memory).
const MAX_LINE_BYTES: u64 = 1 << 20;

/// The next line of `reader` into `line` (cleared first), at most [`MAX_LINE_BYTES`];
/// its length, 0 at the end.
fn read_line_capped(
    reader: &mut impl BufRead,
    line: &mut String,
    file: &Path,
) -> Result<usize, BatchError> {
    line.clear();
    let n = std::io::Read::take(&mut *reader, MAX_LINE_BYTES)
        .read_line(line)
        .map_err(|e| io_failed(file, e))?;
    if n as u64 == MAX_LINE_BYTES && !line.ends_with('\n') {
        return Err(BatchError::input(format!(
            "{}: a line longer than {MAX_LINE_BYTES} bytes: not a batch's CSV",
            file.display()
        )));
    }
    Ok(n)
}

/// Read the rows an interrupted run left in `out`: check the header, drop a partial
/// last line, and return the rows' indices and outcomes for the summary.
fn existing_rows(
    plan: &Plan,
    out: &Path,
    head: &str,
    range: &std::ops::Range<usize>,
) -> Result<(u64, Vec<Row>), BatchError> {
    let width = plan.names.len();
    let file = File::open(out).map_err(|e| unopenable(out, e))?;
    let mut reader = BufReader::new(file);
    let mut line = String::new();
    let mut good_bytes = 0u64;
    read_line_capped(&mut reader, &mut line, out)?;
    if line.is_empty() {
        return Ok((0, vec![]));
    }
    if line != head {
        return Err(BatchError::input(format!(
            "{} already exists and holds another batch (its header differs); remove it or choose another --out",
            out.display()
        )));
    }
    good_bytes += line.len() as u64;
    let mut rows = Vec::new();
    while rows.len() < range.len() {
        let n = read_line_capped(&mut reader, &mut line, out)?;
        if n == 0 || !line.ends_with('\n') {
            break; // end, or a partial last line: redone
        }
        let expected = range.start + rows.len();
        // A row counts only if it is this batch's row at this place, inputs included.
        let row = parse_row(&line, width)
            .filter(|r| r.index == expected && r.values == plan.values(expected));
        match row {
            Some(r) => rows.push(r),
            None => break, // not a complete row of this batch: redo from here
        }
        good_bytes += n as u64;
    }
    Ok((good_bytes, rows))
}

/// Split a CSV line on commas outside quotes.
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.trim_end_matches(['\n', '\r']).chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// A row as written by [`Row::to_csv`]; `width` = number of grid variables.
pub fn parse_row(line: &str, width: usize) -> Option<Row> {
    let f = split_csv(line);
    if f.len() != 1 + width + RESULT_COLUMNS.len() {
        return None;
    }
    let index = f[0].parse().ok()?;
    let values = f[1..=width]
        .iter()
        .map(|v| v.parse().ok())
        .collect::<Option<Vec<f64>>>()?;
    let r = &f[1 + width..];
    let outcome = match r[0].as_str() {
        "ok" => Outcome::Done {
            release_time_s: r[1].parse().ok()?,
            range_m: r[2].parse().ok()?,
            release_speed_m_s: r[3].parse().ok()?,
            release_angle_deg: r[4].parse().ok()?,
            acceptable: r[5].parse().ok()?,
            first_violation: r[6].clone(),
            work: crate::simulate::throw::Work {
                steps_accepted: r[7].parse().ok()?,
                steps_rejected: r[8].parse().ok()?,
                rhs_evals: r[9].parse().ok()?,
                jacobian_evals: r[10].parse().ok()?,
                lu_factorizations: 0,
            },
            release_at_end: r[12].parse().ok()?,
        },
        "failed" => Outcome::Failed(r[11].clone()),
        _ => return None,
    };
    Some(Row {
        index,
        values,
        outcome,
    })
}

/// Where the inputs of a batch's CSV are recorded: `<out>.meta.json`.
pub fn meta_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".meta.json");
    out.with_file_name(name)
}

/// Everything that produced a batch: the experiment, the spec it started from (as RON),
/// the compiled structure, and for a shard which one (`{"k": 2, "n": 4}`, 1-based). A
/// resumed run must match it exactly, and so must the shards `merge` joins; a single
/// run's record has no `shard`, and is what `merge` writes beside the merged file.
pub fn metadata(plan: &Plan, shard: Option<(usize, usize)>) -> String {
    let mut v = serde_json::json!({
        "experiment": plan.experiment,
        "spec_path": plan.spec_path.display().to_string(),
        "spec": model_spec::to_ron(&plan.base),
        "compiled_structure": crate::model::generated::arm::STRUCTURE,
        "throws": plan.len(),
        "columns": plan.names,
    });
    if let Some((k, n)) = shard {
        v["shard"] = serde_json::json!({ "k": k + 1, "n": n });
    }
    serde_json::to_string_pretty(&v).expect("plain data serialises") + "\n"
}

/// The shard a record names (0-based k, n), `None` for a single run; `Err` if the text is
/// no record.
fn recorded_shard(meta: &str) -> Result<Option<(usize, usize)>, ()> {
    let v: serde_json::Value = serde_json::from_str(meta).map_err(|_| ())?;
    let Some(shard) = v.get("shard") else {
        return Ok(None);
    };
    let k = shard.get("k").and_then(|k| k.as_u64()).ok_or(())? as usize;
    let n = shard.get("n").and_then(|n| n.as_u64()).ok_or(())? as usize;
    if k == 0 || k > n {
        return Err(());
    }
    Ok(Some((k - 1, n)))
}

/// "shard 2/4" or "a single run".
fn shard_words(shard: Option<(usize, usize)>) -> String {
    match shard {
        Some((k, n)) => format!("shard {}/{n}", k + 1),
        None => "a single run".into(),
    }
}

/// The top-level fields in which two records differ, for a message.
fn differing_fields(a: &str, b: &str) -> String {
    let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) = (
        serde_json::from_str::<serde_json::Value>(a),
        serde_json::from_str::<serde_json::Value>(b),
    ) else {
        return "it is not a batch's record".into();
    };
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    let differ: Vec<&str> = keys
        .into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| k.as_str())
        .collect();
    format!("it records another {}", differ.join(", "))
}

/// Why the file `out` may not be written for a batch whose record is `meta`: it exists
/// and holds another batch, or nothing records what produced it. `None`: it does not
/// exist, or it holds this batch.
fn foreign_file(out: &Path, meta: &str) -> Option<BatchError> {
    if !out.exists() {
        return None;
    }
    if out.is_dir() {
        return Some(BatchError::input(format!(
            "{} is a directory; name a file",
            out.display()
        )));
    }
    let meta_path = meta_path(out);
    match model_spec::read_input_file(&meta_path) {
        Ok(m) if m == meta => None,
        Ok(m) => {
            let (theirs, ours) = (recorded_shard(&m), recorded_shard(meta));
            Some(BatchError::input(match (theirs, ours) {
                (Ok(t), Ok(o)) if t != o && m == metadata_with_shard(meta, t) => format!(
                    "{} holds {} of this batch, not {}; give each shard its own --out",
                    out.display(),
                    shard_words(t),
                    shard_words(o)
                ),
                _ => format!(
                    "{} already exists and holds another batch ({} records other inputs: {}); remove both or choose another --out",
                    out.display(),
                    meta_path.display(),
                    differing_fields(&m, meta).trim_start_matches("it records another ")
                ),
            }))
        }
        Err(_) => Some(BatchError::input(format!(
            "{} already exists but {} does not, so what produced it is unknown; remove it or choose another --out",
            out.display(),
            meta_path.display()
        ))),
    }
}

/// `meta` with its shard replaced by `shard`.
fn metadata_with_shard(meta: &str, shard: Option<(usize, usize)>) -> String {
    let Ok(mut v) = serde_json::from_str::<serde_json::Value>(meta) else {
        return String::new();
    };
    if let Some(o) = v.as_object_mut() {
        match shard {
            Some((k, n)) => {
                o.insert("shard".into(), serde_json::json!({ "k": k + 1, "n": n }));
            }
            None => {
                o.remove("shard");
            }
        }
    }
    serde_json::to_string_pretty(&v).expect("plain data serialises") + "\n"
}

/// Run (or resume) a plan's throws into `out` (CSV), recording its inputs beside it in
/// `<out>.meta.json`. Everything [`prepare`] checks is checked before a file is touched.
pub fn run(plan: &Plan, out: &Path, opts: &RunOptions) -> Result<Summary, BatchError> {
    let solver = prepare(plan)?;
    let range = match opts.shard {
        Some((k, n)) => shard_range(plan.len(), k, n),
        None => 0..plan.len(),
    };
    let head = header(plan);
    let mut summary = Summary::default();
    let mut file;
    let mut next = range.start;
    let meta_path = meta_path(out);
    let meta = metadata(plan, opts.shard);
    if let Some(e) = foreign_file(out, &meta) {
        return Err(e);
    }
    if out.exists() {
        let (good, rows) = existing_rows(plan, out, &head, &range)?;
        file = OpenOptions::new()
            .write(true)
            .open(out)
            .map_err(|e| unopenable(out, e))?;
        if good == 0 {
            file.set_len(0)
                .and_then(|_| file.write_all(head.as_bytes()))
        } else {
            file.set_len(good)
                .and_then(|_| file.seek(SeekFrom::End(0)).map(|_| ()))
        }
        .map_err(|e| io_failed(out, e))?;
        for r in &rows {
            summary.add(r.index, &r.values, &r.outcome);
        }
        summary.resumed = rows.len();
        next += rows.len();
    } else {
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| folder_unusable(dir, out, e))?;
        }
        File::create(&meta_path)
            .map_err(|e| unopenable(&meta_path, e))?
            .write_all(meta.as_bytes())
            .map_err(|e| io_failed(&meta_path, e))?;
        file = File::create(out).map_err(|e| unopenable(out, e))?;
        file.write_all(head.as_bytes())
            .map_err(|e| io_failed(out, e))?;
    }

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .map_err(|e| BatchError::internal(format!("cannot start threads: {e}")))?;
    let threads = pool.current_num_threads();
    let started = Instant::now();
    let mut last_report = Instant::now();
    let todo = range.end - next;
    let mut done_now = 0usize;
    // Chunks long enough to keep every thread busy, short enough that an interruption
    // loses little and progress is smooth.
    let chunk = test_chunk().unwrap_or((threads * 16 * crate::simulate::lanes::LANES).max(16));
    while next < range.end {
        let end = (next + chunk).min(range.end);
        let rows = rows_on(&pool, plan, &solver, next..end);
        let mut text = String::new();
        for r in &rows {
            text.push_str(&r.to_csv());
            summary.add(r.index, &r.values, &r.outcome);
        }
        file.write_all(text.as_bytes())
            .and_then(|_| file.flush())
            .map_err(|e| io_failed(out, e))?;
        done_now += rows.len();
        next = end;
        let report_every = match opts.progress {
            Progress::Bar => Duration::from_millis(200),
            Progress::Lines => Duration::from_secs(5),
            Progress::Quiet => Duration::MAX,
        };
        if last_report.elapsed() >= report_every
            || (next == range.end && opts.progress == Progress::Bar)
        {
            last_report = Instant::now();
            let secs = started.elapsed().as_secs_f64();
            let rate = done_now as f64 / secs.max(1e-9);
            let eta = (todo - done_now) as f64 / rate.max(1e-9);
            let line = format!(
                "{}: {}/{} throws, {:.0} throws/s on {threads} threads, ETA {}",
                plan.experiment.name,
                next - range.start,
                range.len(),
                rate,
                human_duration(eta)
            );
            match opts.progress {
                Progress::Bar => eprint!("\r{line}   "),
                Progress::Lines => eprintln!("{line}"),
                Progress::Quiet => {}
            }
        }
    }
    if opts.progress == Progress::Bar && todo > 0 {
        eprintln!();
    }
    summary.elapsed = started.elapsed();
    Ok(summary)
}

/// The rows of throws `range` of a plan on `pool`'s threads, in index order.
fn rows_on(
    pool: &rayon::ThreadPool,
    plan: &Plan,
    solver: &Rosenbrock,
    range: std::ops::Range<usize>,
) -> Vec<Row> {
    // Blocks of a few lane-fulls per task: enough to keep the lanes busy, small enough
    // to share the range among the threads.
    let block = 4 * crate::simulate::lanes::LANES;
    let end = range.end;
    pool.install(|| {
        range
            .step_by(block)
            .collect::<Vec<_>>()
            .into_par_iter()
            .flat_map_iter(|b| run_range(plan, solver, b..(b + block).min(end)))
            .collect()
    })
}

/// The rows of throws `range` of a plan on `threads` threads (0: all cores), in index
/// order: the rows [`run`] writes, computed as it computes them, with nothing written.
pub fn rows(
    plan: &Plan,
    solver: &Rosenbrock,
    range: std::ops::Range<usize>,
    threads: usize,
) -> Result<Vec<Row>, BatchError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| BatchError::internal(format!("cannot start threads: {e}")))?;
    Ok(rows_on(&pool, plan, solver, range))
}

/// The chunk size `THROWSIM_BATCH_CHUNK` asks for (tests only; see the module docs).
fn test_chunk() -> Option<usize> {
    std::env::var("THROWSIM_BATCH_CHUNK")
        .ok()
        .and_then(|s| s.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
}

/// The same file, whether or not it exists yet (its folder resolved), for comparing
/// paths named in different ways.
fn same_file(a: &Path, b: &Path) -> bool {
    fn resolved(p: &Path) -> Option<PathBuf> {
        if let Ok(c) = p.canonicalize() {
            return Some(c);
        }
        let name = p.file_name()?;
        let dir = match p.parent().filter(|d| !d.as_os_str().is_empty()) {
            Some(d) => d.canonicalize().ok()?,
            None => std::env::current_dir().ok()?,
        };
        Some(dir.join(name))
    }
    match (resolved(a), resolved(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// Combine shard files (any order) into the file one run would have written, and write
/// the record a single run writes beside it, so that the merged file can be resumed and
/// checked like one.
///
/// Nothing is taken on trust: each shard's `.meta.json` must record this batch (the
/// experiment, spec, solver and compiled equations) and the shard it is; the shards must
/// be one split (same N, each K once, none missing); every row must be, in order, the
/// grid's throw at its index with the grid's inputs, written as a run writes it. `out`
/// may not be a shard, a shard's record or the spec, nor an existing file of another
/// batch.
pub fn merge(plan: &Plan, shards: &[PathBuf], out: &Path) -> Result<usize, BatchError> {
    let head = header(plan);
    let width = plan.names.len();
    let single = metadata(plan, None);
    for s in shards {
        if same_file(out, s) || same_file(out, &meta_path(s)) {
            return Err(BatchError::input(format!(
                "--out {}: is one of the shards being merged (or its record); name a new file",
                out.display()
            )));
        }
    }
    if same_file(out, &plan.spec_path) {
        return Err(BatchError::input(format!(
            "--out {}: is the batch's spec; name a new file",
            out.display()
        )));
    }
    if let Some(e) = foreign_file(out, &single) {
        return Err(e);
    }
    // Each shard's identity, from its record.
    let mut parts: Vec<((usize, usize), &PathBuf)> = Vec::new();
    for s in shards {
        let record = meta_path(s);
        let meta = model_spec::read_input_file(&record).map_err(|e| {
            BatchError::input(format!(
                "{}: {} cannot be read ({e}), so what produced the shard is unknown",
                s.display(),
                record.display()
            ))
        })?;
        let shard = recorded_shard(&meta).map_err(|_| {
            BatchError::input(format!(
                "{}: {} is not a batch's record",
                s.display(),
                record.display()
            ))
        })?;
        if meta != metadata(plan, shard) {
            return Err(BatchError::input(format!(
                "{}: not a shard of this batch: {} ({})",
                s.display(),
                record.display(),
                differing_fields(&meta, &metadata(plan, shard))
            )));
        }
        parts.push((shard.unwrap_or((0, 1)), s));
    }
    parts.sort_by_key(|p| p.0 .0);
    let n = parts.first().map_or(1, |p| p.0 .1);
    if let Some(((_, other), s)) = parts.iter().find(|p| p.0 .1 != n) {
        return Err(BatchError::input(format!(
            "{} is a shard of {other}, {} of {n}: the shards of one split share their N",
            s.display(),
            parts[0].1.display()
        )));
    }
    for w in parts.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(BatchError::input(format!(
                "{} and {} are both {}: throw {} is in two shards",
                w[0].1.display(),
                w[1].1.display(),
                shard_words(Some(w[0].0)),
                shard_range(plan.len(), w[0].0 .0, n).start
            )));
        }
    }
    for k in 0..n {
        if !parts.iter().any(|p| p.0 .0 == k) {
            let r = shard_range(plan.len(), k, n);
            return Err(BatchError::input(format!(
                "throw {} is in no shard: {} (throws {} to {}) is missing",
                r.start,
                shard_words(Some((k, n))),
                r.start,
                r.end.saturating_sub(1)
            )));
        }
    }

    // Write beside `out` and rename at the end, so `out` is whole or untouched.
    let mut partial_name = out.file_name().unwrap_or_default().to_os_string();
    partial_name.push(".merging");
    let partial = out.with_file_name(partial_name);
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| folder_unusable(dir, out, e))?;
    }
    let mut writer =
        std::io::BufWriter::new(File::create(&partial).map_err(|e| unopenable(&partial, e))?);
    let written = (|| {
        writer
            .write_all(head.as_bytes())
            .map_err(|e| io_failed(&partial, e))?;
        let mut line = String::new();
        let mut count = 0;
        for ((k, _), s) in &parts {
            let range = shard_range(plan.len(), *k, n);
            let mut reader = BufReader::new(File::open(s).map_err(|e| unopenable(s, e))?);
            read_line_capped(&mut reader, &mut line, s)?;
            if line != head {
                return Err(BatchError::input(format!(
                    "{}: not a shard of this batch (header differs)",
                    s.display()
                )));
            }
            let mut index = range.start;
            loop {
                let got = read_line_capped(&mut reader, &mut line, s)?;
                if got == 0 {
                    break;
                }
                if !line.ends_with('\n') {
                    return Err(BatchError::input(format!(
                        "{}: ends with a partial row; finish that shard first (run its command again)",
                        s.display()
                    )));
                }
                let row = parse_row(&line, width).ok_or_else(|| {
                    BatchError::input(format!("{}: unreadable row {line:?}", s.display()))
                })?;
                if index >= range.end {
                    return Err(BatchError::input(format!(
                        "{}: holds more rows than {}'s {} throws",
                        s.display(),
                        shard_words(Some((*k, n))),
                        range.len()
                    )));
                }
                if row.index != index || row.values != plan.values(index) {
                    return Err(BatchError::input(format!(
                        "{}: row {:?} is not throw {index} of this batch (its inputs are {:?})",
                        s.display(),
                        line.trim_end(),
                        plan.values(index)
                    )));
                }
                if row.to_csv() != line {
                    return Err(BatchError::input(format!(
                        "{}: row {:?} is not as a run writes it (edited?)",
                        s.display(),
                        line.trim_end()
                    )));
                }
                writer
                    .write_all(line.as_bytes())
                    .map_err(|e| io_failed(&partial, e))?;
                index += 1;
                count += 1;
            }
            if index < range.end {
                return Err(BatchError::input(format!(
                    "{}: ends after {} of {}'s {} throws; finish that shard first (run its command again)",
                    s.display(),
                    index - range.start,
                    shard_words(Some((*k, n))),
                    range.len()
                )));
            }
        }
        writer.flush().map_err(|e| io_failed(&partial, e))?;
        Ok(count)
    })();
    let count = match written {
        Ok(count) => count,
        Err(e) => {
            let _ = std::fs::remove_file(&partial);
            return Err(e);
        }
    };
    let record = meta_path(out);
    let finished = File::create(&record)
        .map_err(|e| unopenable(&record, e))
        .and_then(|mut f| {
            f.write_all(single.as_bytes())
                .map_err(|e| io_failed(&record, e))
        })
        .and_then(|_| std::fs::rename(&partial, out).map_err(|e| io_failed(out, e)));
    if let Err(e) = finished {
        let _ = std::fs::remove_file(&partial);
        return Err(e);
    }
    Ok(count)
}

/// The best acceptable throw of a batch's CSV (`text`, as `throwsim batch` wrote it
/// for `plan`): its index, range (m) and spec. Ties go to the lower index, as in the
/// batch's own summary.
pub fn best_of_batch(
    plan: &Plan,
    text: &str,
    file: &Path,
) -> Result<(usize, f64, model_spec::ArmSpec), BatchError> {
    let input = |m: String| BatchError::input(m);
    let mut lines = text.split_inclusive('\n');
    let head = lines.next().unwrap_or("");
    if head != header(plan) {
        return Err(input(format!(
            "{}: its header is not that of experiment {:?} (is it that experiment's CSV?)",
            file.display(),
            plan.experiment.name
        )));
    }
    let mut best: Option<(usize, f64)> = None;
    for (n, line) in lines.enumerate() {
        if !line.ends_with('\n') {
            break; // a partial last line of an interrupted run
        }
        let row = parse_row(line, plan.names.len())
            .ok_or_else(|| input(format!("{}:{}: unreadable row", file.display(), n + 2)))?;
        if row.index >= plan.len() || row.values != plan.values(row.index) {
            return Err(input(format!(
                "{}:{}: row {} does not hold that throw's inputs in experiment {:?}",
                file.display(),
                n + 2,
                row.index,
                plan.experiment.name
            )));
        }
        if let Outcome::Done {
            acceptable: true,
            range_m,
            ..
        } = row.outcome
        {
            if best.is_none_or(|b| range_m > b.1 || (range_m == b.1 && row.index < b.0)) {
                best = Some((row.index, range_m));
            }
        }
    }
    let (index, range) =
        best.ok_or_else(|| input(format!("{}: no acceptable throw", file.display())))?;
    let spec = plan
        .spec(index)
        .map_err(|e| input(format!("{}: throw {index}: {e}", file.display())))?;
    Ok((index, range, spec))
}

/// The largest shift of an activation time in the varied batch of `throwsim bench`, its
/// criterion bench and the comparisons of docs/performance.md (s). A measurement
/// setting, not a model number: one value, so that their figures are of the same batch.
pub const VARIED_JITTER_S: f64 = 0.02;

/// `n` throws of `base` with every onset and offset moved by a uniform random amount of up
/// to ±`jitter_s` seconds (onsets kept within [0, 0.9·end time], offsets at least 1 ms
/// after their onset), from a fixed seed: the same batch on every run and machine. The
/// varied throws `throwsim bench` times and checks, and the levers of
/// docs/performance.md are measured on.
pub fn varied(base: &model_spec::Model, n: usize, jitter_s: f64) -> Vec<model_spec::Model> {
    let mut rng = testkit::SplitMix64(0x7405);
    (0..n)
        .map(|_| {
            let mut m = base.clone();
            for acts in &mut m.schedule {
                for act in acts.iter_mut() {
                    let d = (2.0 * rng.next_f64() - 1.0) * jitter_s;
                    act.on_s = (act.on_s + d).clamp(0.0, m.end_time_s * 0.9);
                    if let Some(off) = act.off_s.as_mut() {
                        let d = (2.0 * rng.next_f64() - 1.0) * jitter_s;
                        *off = (*off + d).max(act.on_s + 1e-3);
                    }
                }
            }
            m
        })
        .collect()
}
