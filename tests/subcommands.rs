//! Every subcommand through the `throwsim` binary as a user runs it, asserting what it
//! prints and writes against values known independently: `check`'s summary against
//! Table M1, `codegen` against the committed snapshot, `throw`'s options against each
//! other and the documented throws, `batch` rows against single throws, shards merged
//! against one run byte for byte, `reproduce throws` against its snapshot and
//! docs/reproduction.md, `bench` and `optimize` against the relations their numbers
//! obey.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn run_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_throwsim"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the throwsim binary runs")
}

/// Run from the workspace root; the stdout of a successful run.
fn ok(args: &[&str]) -> String {
    ok_in(root(), args)
}

fn ok_in(dir: &Path, args: &[&str]) -> String {
    let o = run_in(dir, args);
    assert!(
        o.status.success(),
        "throwsim {args:?} failed ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("UTF-8 output")
}

/// A run that must fail: its stderr.
fn fails_in(dir: &Path, args: &[&str]) -> String {
    let o = run_in(dir, args);
    assert!(
        !o.status.success(),
        "throwsim {args:?} should fail but printed:\n{}",
        String::from_utf8_lossy(&o.stdout)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(args: &[&str]) -> Value {
    let text = ok(args);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{args:?}: {e}\n{text}"))
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

/// The same double up to serde_json's float parsing, which (without its
/// `float_roundtrip` feature) may land an ulp off the printed shortest decimal.
fn same_double(a: f64, b: f64) -> bool {
    (a - b).abs() <= 2.0 * f64::EPSILON * b.abs()
}

/// A fresh folder for one test.
fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("subcommands-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The first line of `text` that starts (after spaces) with `label`, without those
/// spaces.
fn line_of<'a>(text: &'a str, label: &str) -> &'a str {
    text.lines()
        .map(str::trim_start)
        .find(|l| l.starts_with(label))
        .unwrap_or_else(|| panic!("no `{label}` line in\n{text}"))
}

fn words(line: &str) -> Vec<&str> {
    line.split_whitespace().collect()
}

/// arm.ron with one edit (the text must occur once).
fn edited_arm(from: &str, to: &str) -> String {
    let arm = std::fs::read_to_string(root().join("model-spec/arm.ron")).unwrap();
    assert_eq!(arm.matches(from).count(), 1, "{from}");
    arm.replacen(from, to, 1)
}

// --- check ----------------------------------------------------------------------------

#[test]
fn check_summarises_the_model_it_reads() {
    let out = ok(&["check"]);
    assert_eq!(out.lines().next(), Some("model-spec/arm.ron: valid"));
    assert!(out
        .contains("3 segments, 6 muscles, 12 states (joint angles, joint velocities, CC angles)"));
    // Table M1 and Table M3's joint limits, Chapter 2's initial angles.
    for (name, mass, length, limits, start) in [
        ("upper_arm", "2.296", "0.3500", "[-0.70, +3.70]", "+0.087"),
        ("forearm", "1.312", "0.2975", "[-2.91, +0.00]", "-0.175"),
        ("hand", "0.672", "0.1700", "[-1.70, +1.74]", "-0.262"),
    ] {
        let row = line_of(&out, name);
        let w = words(row);
        assert_eq!((w[1], w[3]), (mass, length), "{row}");
        assert!(
            row.contains(&format!("limits {limits} rad, starts at {start} rad")),
            "{row}"
        );
    }
    // Table M2's MMAX, Table M3's torque limits, Table R1-2's schedule.
    for (name, mmax, limit, schedule) in [
        ("SE", "80.0", "190.0", "on from 0.200 s"),
        ("SF", "65.0", "170.0", "on 0.000-0.100 s"),
        ("EE", "50.0", "115.0", "on from 0.280 s"),
        ("EF", "60.0", "140.0", "on 0.000-0.225 s"),
        ("WF", "15.0", "35.0", "on from 0.270 s"),
        ("WE", "10.0", "23.0", "on 0.050-0.250 s"),
    ] {
        let row = line_of(&out, &format!("{name} "));
        let w = words(row);
        assert_eq!((w[4], w[7]), (mmax, limit), "{row}");
        assert!(row.ends_with(schedule), "{row}");
    }
    assert!(out.contains("landing plane 1.76 m below the shoulder"));
    assert!(out.contains("structure: the one compiled into this binary"));
    // The same file named on the command line gives the same summary.
    assert_eq!(ok(&["check", "model-spec/arm.ron"]), out);
    // A copy with an edit: the edit is what is summarised.
    let dir = tmp("check");
    let copy = dir.join("heavy.ron");
    std::fs::write(&copy, edited_arm("mass_kg: 1.312", "mass_kg: 1.4")).unwrap();
    let heavy = ok(&["check", copy.to_str().unwrap()]);
    assert_eq!(words(line_of(&heavy, "forearm"))[1], "1.400");
    assert!(heavy.starts_with(&format!("{}: valid", copy.display())));
    // Another structure: summarised, and said to need a rebuild.
    let two = ok(&["check", "tests/fixtures/two_segment.ron"]);
    assert!(two.contains("2 segments, 4 muscles, 8 states"), "{two}");
    assert!(!two.contains("hand "), "{two}");
    assert!(
        two.contains(
            "structure: differs from the compiled one; simulating it needs a rebuild with THROWSIM_SPEC=tests/fixtures/two_segment.ron"
        ),
        "{two}"
    );
}

// --- codegen --------------------------------------------------------------------------

#[test]
fn codegen_prints_the_compiled_equations_or_those_of_a_spec() {
    let compiled = ok(&["codegen"]);
    // What is compiled in is the committed snapshot of arm.ron's generated code (which
    // codegen/tests/generate.rs keeps equal to the generator's output)...
    let golden = std::fs::read_to_string(root().join("tests/golden/arm.generated.rs")).unwrap();
    assert!(
        compiled == golden,
        "`throwsim codegen` differs from tests/golden/arm.generated.rs"
    );
    // ... and what --spec generates from the same file.
    assert!(ok(&["codegen", "--spec", "model-spec/arm.ron"]) == compiled);
    assert!(compiled.contains("pub const N_JOINTS: usize = 3;"));
    for (spec, joints, muscles, names) in [
        (
            "tests/fixtures/two_segment.ron",
            2,
            4,
            "JOINT_NAMES: [&str; N_JOINTS] = [\"shoulder\", \"elbow\"];",
        ),
        (
            "tests/fixtures/four_segment.ron",
            4,
            8,
            "JOINT_NAMES: [&str; N_JOINTS] = [\"shoulder\", \"elbow\", \"wrist\", \"grip\"];",
        ),
    ] {
        let code = ok(&["codegen", "--spec", spec]);
        assert!(
            code.contains(&format!("pub const N_JOINTS: usize = {joints};")),
            "{spec}"
        );
        assert!(
            code.contains(&format!("pub const N_MUSCLES: usize = {muscles};")),
            "{spec}"
        );
        assert!(
            code.contains(&format!("pub const DIM: usize = {};", 2 * joints + muscles)),
            "{spec}"
        );
        assert!(code.contains(names), "{spec}");
        assert!(code.starts_with("// @generated"), "{spec}");
    }
}

// --- throw ----------------------------------------------------------------------------

fn schedule(v: &Value) -> Vec<String> {
    v["schedule"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect()
}

/// The text's range and release (rounded to 1 mm and 1 ms) agree with the JSON's.
fn text_agrees_with_json(args: &[&str]) -> Value {
    let v = json(&[args, &["--json"]].concat());
    let text = ok(args);
    let range: f64 = words(line_of(&text, "range"))[1].parse().unwrap();
    let release: f64 = words(line_of(&text, "release"))[1].parse().unwrap();
    assert!((range - num(&v["range_m"])).abs() < 5e-4, "{args:?}");
    assert!(
        (release - num(&v["release_time_s"])).abs() < 5e-4,
        "{args:?}"
    );
    assert!(
        line_of(&text, "schedule").ends_with(&schedule(&v).join("; ")),
        "{args:?}"
    );
    v
}

#[test]
fn throw_muscle_replaces_a_muscles_schedule() {
    let optimal = json(&["throw", "--json"]);
    // The poor throw of Results 1: agonists at 0.150, 0.200, 0.220 s.
    let poor = text_agrees_with_json(&[
        "throw", "--muscle", "SE=0.15", "--muscle", "EE=0.2", "--muscle", "WF=0.22",
    ]);
    assert_eq!(
        schedule(&poor),
        [
            "SE from 0.150 s",
            "SF 0.000-0.100 s",
            "EE from 0.200 s",
            "EF 0.000-0.225 s",
            "WF from 0.220 s",
            "WE 0.050-0.250 s"
        ]
    );
    // docs/reproduction.md's table (rtol 1e-10): released at 0.350 s, 12.761 m.
    assert_eq!(num(&poor["release_time_s"]), 0.35);
    assert!(
        (num(&poor["range_m"]) - 12.761).abs() < 1e-3,
        "{}",
        poor["range_m"]
    );
    assert!(num(&optimal["range_m"]) - num(&poor["range_m"]) > 2.0);
    // A muscle switched on twice: the first --muscle replaces, the second adds.
    let twice = text_agrees_with_json(&["throw", "--muscle", "SF=0:0.1", "--muscle", "SF=0.235"]);
    assert_eq!(schedule(&twice)[1], "SF 0.000-0.100 s, from 0.235 s");
    assert_eq!(schedule(&twice)[0], "SE from 0.200 s");
    // The shoulder flexor pulling against the throw from 0.235 s costs most of it.
    assert!(num(&twice["range_m"]) < 10.0, "{}", twice["range_m"]);
}

#[test]
fn throw_set_changes_the_spec_s_numbers() {
    let base = json(&["throw", "--json"]);
    // A stronger shoulder extensor throws farther, with a higher peak torque.
    let strong = text_agrees_with_json(&["throw", "--set", "muscles.SE.mmax_nm=88"]);
    assert!(
        num(&strong["range_m"]) > num(&base["range_m"]) + 0.005,
        "{} vs {}",
        strong["range_m"],
        base["range_m"]
    );
    assert!(num(&strong["peak_torque_nm"][0]) > num(&base["peak_torque_nm"][0]));
    // A heavier forearm throws shorter.
    let heavy = text_agrees_with_json(&["throw", "--set", "segments.forearm.mass_kg=1.4"]);
    assert!(num(&heavy["range_m"]) < num(&base["range_m"]) - 0.02);
    // Two --set at once: both apply (not just the last).
    let both = json(&[
        "throw",
        "--json",
        "--set",
        "muscles.SE.mmax_nm=88",
        "--set",
        "segments.forearm.mass_kg=1.4",
    ]);
    for one in [&strong, &heavy] {
        assert_ne!(both["range_m"], one["range_m"]);
    }
}

#[test]
fn throw_spec_reads_the_file_it_is_given() {
    let base = json(&["throw", "--json"]);
    assert_eq!(
        json(&["throw", "--json", "--spec", "model-spec/arm.ron"]),
        base
    );
    // A copy of arm.ron with a heavier forearm is the --set of that number.
    let dir = tmp("spec");
    let copy = dir.join("heavy.ron");
    std::fs::write(&copy, edited_arm("mass_kg: 1.312", "mass_kg: 1.4")).unwrap();
    let mut from_file = json(&["throw", "--json", "--spec", copy.to_str().unwrap()]);
    let mut from_set = json(&["throw", "--json", "--set", "segments.forearm.mass_kg=1.4"]);
    assert_eq!(from_file["spec"], copy.display().to_string());
    assert_ne!(from_file["range_m"], base["range_m"]);
    from_file["spec"] = Value::Null;
    from_set["spec"] = Value::Null;
    assert_eq!(from_file, from_set);
}

#[test]
fn throw_method_and_rtol_choose_the_integrator() {
    let base = json(&["throw", "--json"]);
    let steps = |v: &Value| v["work"]["steps_accepted"].as_u64().unwrap();
    for (method, rtol, name) in [
        ("rodas4", "1e-6", "Rodas4"),
        ("ros3p", "1e-6", "Ros3p"),
        ("rosenbrock23", "1e-5", "Rosenbrock23"),
        ("RODAS5P", "1e-10", "Rodas5P"),
    ] {
        let args = ["throw", "--method", method, "--rtol", rtol];
        let v = text_agrees_with_json(&args);
        assert_eq!(v["method"], name);
        assert_eq!(num(&v["rtol"]), rtol.parse::<f64>().unwrap());
        // The same throw, to the method's accuracy.
        assert_eq!(v["release_time_s"], base["release_time_s"], "{method}");
        assert!(
            (num(&v["range_m"]) - num(&base["range_m"])).abs() < 1e-3,
            "{method}: {} vs {}",
            v["range_m"],
            base["range_m"]
        );
        assert_ne!(v["work"], base["work"], "{method} did the default's work");
        let text = ok(&args);
        assert!(
            line_of(&text, "integrator").starts_with(&format!("integrator  {name}, rtol {rtol}:")),
            "{text}"
        );
    }
    // Tighter is more steps and closer to the converged range (15.0918399799 m,
    // runtime/tests/throw.rs); looser is fewer.
    let tight = json(&["throw", "--json", "--rtol", "1e-10"]);
    let loose = json(&["throw", "--json", "--rtol", "1e-5"]);
    assert!(steps(&tight) > steps(&base) && steps(&base) > steps(&loose));
    let converged = 15.091_839_979_9;
    assert!((num(&tight["range_m"]) - converged).abs() < 1e-8);
    assert!(
        (num(&tight["range_m"]) - converged).abs() < (num(&loose["range_m"]) - converged).abs()
    );
}

// --- batch, shards and merge ----------------------------------------------------------

/// 3 × 2 × 2 = 12 short throws around the thesis optimum.
const SMALL: &str = r#"Experiment(
    name: "small",
    set: ["throw.end_time_s=0.42"],
    grid: [
        Range(var: "SE.on_s", from: 0.19, to: 0.21, step: 0.01),
        List(var: "EE.on_s", values: [0.27, 0.28]),
        Zip([List(var: "WE.on_s", values: [0.05, 0.06]), List(var: "WE.duration_s", values: [0.2, 0.15])]),
    ],
)"#;

fn small(dir: &Path) -> PathBuf {
    let exp = dir.join("small.ron");
    std::fs::write(&exp, SMALL).unwrap();
    exp
}

/// The CSV's rows as fields (no field of these rows holds a quoted comma before
/// `acceptable`).
fn rows(csv: &str) -> Vec<Vec<String>> {
    csv.lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn batch_writes_one_row_per_throw_and_summarises_them() {
    let dir = tmp("batch");
    let exp = small(&dir);
    let out = dir.join("small.csv");
    let said = ok(&[
        "batch",
        exp.to_str().unwrap(),
        "--threads",
        "2",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let csv = std::fs::read_to_string(&out).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(
        header[..8],
        [
            "index",
            "SE.on_s",
            "EE.on_s",
            "WE.on_s",
            "WE.duration_s",
            "status",
            "release_time_s",
            "range_m"
        ]
    );
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows = rows(&csv);
    assert_eq!(rows.len(), 12);
    let acceptable: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[col("acceptable")] == "true")
        .collect();
    let unacceptable = rows
        .iter()
        .filter(|r| r[col("acceptable")] == "false")
        .count();
    // "small: 12 throws in <out> (4 acceptable, 8 unacceptable, 0 failed)"
    assert_eq!(
        said.lines().next().unwrap(),
        format!(
            "small: 12 throws in {} ({} acceptable, {unacceptable} unacceptable, 0 failed)",
            out.display(),
            acceptable.len()
        )
    );
    assert!(!acceptable.is_empty() && unacceptable > 0);
    // The best acceptable throw named is the CSV's longest acceptable row.
    let best = acceptable
        .iter()
        .max_by(|a, b| {
            let (x, y): (f64, f64) = (
                a[col("range_m")].parse().unwrap(),
                b[col("range_m")].parse().unwrap(),
            );
            x.total_cmp(&y)
        })
        .unwrap();
    let range: f64 = best[col("range_m")].parse().unwrap();
    let release: f64 = best[col("release_time_s")].parse().unwrap();
    assert_eq!(
        line_of(&said, "best acceptable throw"),
        format!(
            "best acceptable throw: #{}, range {range:.3} m, release {release:.3} s, SE.on_s={} EE.on_s={} WE.on_s={} WE.duration_s={}",
            best[0], best[1], best[2], best[3], best[4]
        )
    );
    // A row is the throw `throw` gives for its inputs (the experiment's rtol, 1e-6).
    let (se, ee, we, dur): (f64, f64, f64, f64) = (
        best[1].parse().unwrap(),
        best[2].parse().unwrap(),
        best[3].parse().unwrap(),
        best[4].parse().unwrap(),
    );
    let alone = json(&[
        "throw",
        "--json",
        "--rtol",
        "1e-6",
        "--set",
        "throw.end_time_s=0.42",
        "--muscle",
        &format!("SE={se}"),
        "--muscle",
        &format!("EE={ee}"),
        "--muscle",
        &format!("WE={we}:{}", we + dur),
    ]);
    assert!(
        same_double(num(&alone["range_m"]), range),
        "{} vs {range}",
        alone["range_m"]
    );
    assert!(same_double(num(&alone["release_time_s"]), release));
    assert_eq!(
        alone["work"]["steps_accepted"]
            .as_u64()
            .unwrap()
            .to_string(),
        best[col("steps_accepted")]
    );
    // Its inputs are recorded beside it; a rerun finds everything done.
    let meta: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("small.csv.meta.json")).unwrap())
            .unwrap();
    assert_eq!(meta["throws"], 12);
    let again = ok(&[
        "batch",
        exp.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        again
            .lines()
            .next()
            .unwrap()
            .ends_with("; 12 were already done"),
        "{again}"
    );
    assert!(!again.contains("throws simulated"), "{again}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), csv);
}

#[test]
fn shards_run_apart_and_merge_into_the_single_run() {
    let dir = tmp("shards");
    let exp = small(&dir);
    let e = exp.to_str().unwrap();
    ok_in(
        &dir,
        &[
            "batch",
            e,
            "--quiet",
            "--threads",
            "1",
            "--out",
            "whole.csv",
        ],
    );
    let whole = std::fs::read_to_string(dir.join("whole.csv")).unwrap();
    // Without --out a shard goes to out/<name>.shard<K>of<N>.csv; shard K of 3 holds
    // throws 4(K-1) to 4K-1.
    for k in 1..=3 {
        let said = ok_in(&dir, &["batch", e, "--quiet", "--shard", &format!("{k}/3")]);
        let file = format!("out/small.shard{k}of3.csv");
        assert!(
            said.starts_with(&format!("small: 4 throws in {file} ")),
            "{said}"
        );
        let text = std::fs::read_to_string(dir.join(&file)).unwrap();
        let expected: String = std::iter::once(whole.lines().next().unwrap())
            .chain(whole.lines().skip(1 + 4 * (k - 1)).take(4))
            .map(|l| format!("{l}\n"))
            .collect();
        assert!(
            text == expected,
            "shard {k} is not rows {}..{} of the single run",
            4 * (k - 1),
            4 * k
        );
    }
    // Merged in any order: the single run's bytes.
    let said = ok_in(
        &dir,
        &[
            "merge",
            e,
            "out/small.shard3of3.csv",
            "out/small.shard1of3.csv",
            "out/small.shard2of3.csv",
            "--out",
            "merged.csv",
        ],
    );
    assert_eq!(said.trim(), "merged.csv: 12 throws from 3 shards");
    assert!(std::fs::read_to_string(dir.join("merged.csv")).unwrap() == whole);
}

#[test]
fn a_shard_resumes_where_it_stopped() {
    let dir = tmp("shard-resume");
    let exp = small(&dir);
    let e = exp.to_str().unwrap();
    let args = ["batch", e, "--quiet", "--shard", "2/3", "--out", "s2.csv"];
    ok_in(&dir, &args);
    let full = std::fs::read_to_string(dir.join("s2.csv")).unwrap();
    // As a killed run leaves it: the header, one row, half of the next.
    let lines: Vec<&str> = full.split_inclusive('\n').collect();
    let cut = format!(
        "{}{}{}",
        lines[0],
        lines[1],
        &lines[2][..lines[2].len() / 2]
    );
    std::fs::write(dir.join("s2.csv"), cut).unwrap();
    let said = ok_in(&dir, &args);
    assert!(
        said.lines()
            .next()
            .unwrap()
            .starts_with("small: 4 throws in s2.csv (")
            && said
                .lines()
                .next()
                .unwrap()
                .ends_with("; 1 were already done"),
        "{said}"
    );
    assert!(said.contains("3 throws simulated"), "{said}");
    assert!(std::fs::read_to_string(dir.join("s2.csv")).unwrap() == full);
    // Its rows are throws 4 to 7.
    let idx: Vec<&str> = full
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(idx, ["4", "5", "6", "7"]);
}

#[test]
fn the_shard_argument_is_k_of_n() {
    let dir = tmp("shard-arg");
    let exp = small(&dir);
    let e = exp.to_str().unwrap();
    for bad in ["0/3", "4/3", "3", "a/3", "1/0", "1/3/5", "2/x"] {
        let err = fails_in(
            &dir,
            &["batch", e, "--quiet", "--shard", bad, "--out", "x.csv"],
        );
        assert!(err.contains(&format!("--shard {bad}")), "{bad}: {err}");
        assert!(!dir.join("x.csv").exists(), "{bad} wrote a file");
    }
    // K = N is the last part, with spaces allowed around the numbers.
    let said = ok_in(
        &dir,
        &[
            "batch", e, "--quiet", "--shard", " 3 / 3 ", "--out", "last.csv",
        ],
    );
    assert!(said.starts_with("small: 4 throws in last.csv"), "{said}");
    let text = std::fs::read_to_string(dir.join("last.csv")).unwrap();
    assert!(text.lines().nth(1).unwrap().starts_with("8,"), "{text}");
    // 12 throws in 5 parts: 2, 2, 3, 2, 3.
    let mut total = 0;
    for k in 1..=5 {
        let out = format!("p{k}.csv");
        ok_in(
            &dir,
            &[
                "batch",
                e,
                "--quiet",
                "--shard",
                &format!("{k}/5"),
                "--out",
                &out,
            ],
        );
        let n = std::fs::read_to_string(dir.join(&out))
            .unwrap()
            .lines()
            .count()
            - 1;
        assert_eq!(n, [2, 2, 3, 2, 3][k - 1], "part {k} of 5");
        total += n;
    }
    assert_eq!(total, 12);
}

#[test]
fn merge_refuses_overlapping_unfinished_and_foreign_shards() {
    let dir = tmp("merge");
    let exp = small(&dir);
    let e = exp.to_str().unwrap();
    for k in 1..=2 {
        ok_in(
            &dir,
            &[
                "batch",
                e,
                "--quiet",
                "--shard",
                &format!("{k}/2"),
                "--out",
                &format!("s{k}.csv"),
            ],
        );
    }
    // The same shard twice.
    let err = fails_in(
        &dir,
        &["merge", e, "s1.csv", "s1.csv", "s2.csv", "--out", "m.csv"],
    );
    assert!(err.contains("throw 0 is in two shards"), "{err}");
    assert!(!dir.join("m.csv").exists());
    // A shard that ends in the middle of a row (its record is the finished shard's).
    let s2 = std::fs::read_to_string(dir.join("s2.csv")).unwrap();
    let s2_meta = dir.join("s2.csv.meta.json");
    std::fs::write(dir.join("cut.csv"), &s2[..s2.len() - 10]).unwrap();
    std::fs::copy(&s2_meta, dir.join("cut.csv.meta.json")).unwrap();
    let err = fails_in(&dir, &["merge", e, "s1.csv", "cut.csv", "--out", "m.csv"]);
    assert!(err.contains("cut.csv: ends with a partial row"), "{err}");
    assert!(!dir.join("m.csv").exists());
    // A shard of another batch (other grid variables): its header differs.
    let other = dir.join("other.ron");
    std::fs::write(
        &other,
        SMALL
            .replace("EE.on_s", "EF.off_s")
            .replace("\"small\"", "\"other\""),
    )
    .unwrap();
    ok_in(
        &dir,
        &[
            "batch",
            other.to_str().unwrap(),
            "--quiet",
            "--shard",
            "2/2",
            "--out",
            "o2.csv",
        ],
    );
    let err = fails_in(&dir, &["merge", e, "s1.csv", "o2.csv", "--out", "m.csv"]);
    assert!(err.contains("o2.csv: not a shard of this batch"), "{err}");
    assert!(!dir.join("m.csv").exists());
    // A shard whose header was edited, with this batch's record: its header differs.
    let edited = s2.replacen("SE.on_s", "SE.onset", 1);
    std::fs::write(dir.join("h2.csv"), edited).unwrap();
    std::fs::copy(&s2_meta, dir.join("h2.csv.meta.json")).unwrap();
    let err = fails_in(&dir, &["merge", e, "s1.csv", "h2.csv", "--out", "m.csv"]);
    assert!(
        err.contains("h2.csv: not a shard of this batch (header differs)"),
        "{err}"
    );
    assert!(!dir.join("m.csv").exists());
    // The two right ones merge.
    ok_in(&dir, &["merge", e, "s2.csv", "s1.csv", "--out", "m.csv"]);
    assert_eq!(
        std::fs::read_to_string(dir.join("m.csv"))
            .unwrap()
            .lines()
            .count(),
        13
    );
}

// --- reproduce ------------------------------------------------------------------------

/// `reproduce throws`'s text without what changes from run to run or with the
/// integrator's step control: the timings and the step counts.
fn masked(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let line = if line.starts_with("wall time ") {
            continue;
        } else if let Some((head, tail)) = line.split_once(" throws in ") {
            // "16 throws in 0.7 s; the model: ..."
            let rest = tail.split_once(" s;").map_or(tail, |(_, r)| r);
            format!("{head} throws in (time) s;{rest}")
        } else if let Some((head, tail)) = line.split_once("(ours: ") {
            let rest = tail.split_once(' ').map_or(tail, |(_, r)| r);
            format!("{head}(ours: (steps) {rest}")
        } else {
            line.to_string()
        };
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out.trim_end().to_string() + "\n"
}

/// Regression snapshot of `throwsim reproduce throws` (the thesis's 16 single throws on
/// the bundled arm, every number to its printed digits), timings and step counts
/// masked. When a change to the model is intended, refresh it with
/// `THROWSIM_BLESS=1 cargo test --test subcommands reproduce`, and the table in
/// docs/reproduction.md, which must show the same numbers.
#[test]
fn reproduce_throws_matches_its_snapshot_and_the_docs() {
    let dir = tmp("reproduce");
    let out = ok(&["reproduce", "throws", "--out", dir.to_str().unwrap()]);
    assert!(out.contains("\n16 throws in "), "{out}");
    let got = masked(&out);
    let path = root().join("tests/golden/reproduce_throws.txt");
    if std::env::var_os("THROWSIM_BLESS").is_some() {
        std::fs::write(&path, &got).unwrap();
    }
    let want = std::fs::read_to_string(&path).unwrap();
    if got != want {
        let first = got
            .lines()
            .zip(want.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(got.lines().count().min(want.lines().count()));
        panic!(
            "reproduce throws differs from tests/golden/reproduce_throws.txt from line {}:\n  now:      {:?}\n  snapshot: {:?}",
            first + 1,
            got.lines().nth(first),
            want.lines().nth(first)
        );
    }
    // docs/reproduction.md shows this table ("Produced by ... reproduce throws"): its
    // first code block after "## The table", masked the same way.
    let doc = std::fs::read_to_string(root().join("docs/reproduction.md")).unwrap();
    let table = doc.split("## The table").nth(1).expect("a table section");
    let block = table
        .split("```\n")
        .nth(1)
        .expect("a code block in the table section");
    let documented = masked(block);
    assert!(
        documented == got,
        "docs/reproduction.md's table differs from `reproduce throws`"
    );
}

// --- bench ----------------------------------------------------------------------------

#[test]
fn bench_reports_its_throws_with_their_error() {
    // bench's default tolerance is the loosest measured setting within a millimetre.
    let default = json(&["bench", "-n", "2", "--check", "0", "--json"]);
    assert_eq!(num(&default["rtol"]), 5e-5, "{default}");
    let args = [
        "bench",
        "-n",
        "16",
        "--check",
        "4",
        "--threads",
        "1",
        "--rtol",
        "1e-8",
    ];
    let v = json(&[&args[..], &["--json"]].concat());
    assert_eq!(v["throws"], 16);
    assert_eq!(v["failed"], 0);
    assert_eq!(v["threads"], 1);
    assert_eq!(v["range_error_checked_throws"], 4);
    assert_eq!(v["method"], "Rodas5P");
    assert_eq!(num(&v["rtol"]), 1e-8);
    assert!(v["engine"].as_str().unwrap().ends_with("SIMD lanes"), "{v}");
    let (rate, secs) = (num(&v["throws_per_s"]), num(&v["seconds"]));
    assert!(rate > 0.0 && (rate * secs - 16.0).abs() < 1e-6, "{v}");
    assert!((num(&v["throws_per_s_per_thread"]) - rate).abs() < 1e-9 * rate);
    assert!(num(&v["throws_per_s_one_at_a_time"]) > 0.0);
    // At rtol 1e-8 the range is within a micrometre of rtol 1e-12's; at 1e-4 it is not.
    let tight = num(&v["range_error_m"]);
    assert!((0.0..1e-6).contains(&tight), "{v}");
    let loose = json(&[
        "bench", "-n", "16", "--check", "4", "--rtol", "1e-4", "--json", "--engine", "scalar",
    ]);
    assert_eq!(loose["engine"], "one throw at a time");
    assert!(loose["throws_per_s_one_at_a_time"].is_number());
    assert!(
        num(&loose["range_error_m"]) > 10.0 * tight.max(1e-9),
        "{loose}"
    );
    assert!(num(&loose["mean_steps"]) < num(&v["mean_steps"]));
    // The text says the same.
    let text = ok(&args);
    assert!(text.starts_with("16 throws in "), "{text}");
    assert!(
        text.contains("one throw at a time: ") && text.contains("the same numbers"),
        "{text}"
    );
    assert!(
        text.contains("over 4 throws checked against rtol 1e-12") && text.contains("; 0 failed"),
        "{text}"
    );
}

#[test]
fn the_instruction_set_level_can_be_forced_and_a_wrong_one_is_refused() {
    let run_with = |isa: &str, args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_throwsim"))
            .args(args)
            .current_dir(root())
            .env("THROWSIM_ISA", isa)
            .output()
            .expect("the throwsim binary runs")
    };
    // The baseline exists on every CPU, and a forced level is the one reported.
    let o = run_with("baseline", &["bench", "-n", "8", "--check", "0", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["isa"], "baseline", "{v}");
    let o = run_with("baseline", &["check"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("  lane kernels: compiled for baseline on this CPU (it has: baseline"),
        "{text}"
    );
    // Unset, the widest level the CPU has.
    let v = json(&["bench", "-n", "8", "--check", "0", "--json"]);
    assert_eq!(v["isa"], lanes::Isa::detected().name(), "{v}");
    // A name that is not a level: an input error (exit 2) that lists the levels.
    let o = run_with("avx1024", &["check"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&o.stderr),
        "error: THROWSIM_ISA=\"avx1024\" is not an instruction-set level: expected one of baseline, avx2, avx512\n"
    );
    // A level this CPU lacks, where there is one.
    if let Some(missing) = lanes::Isa::ALL.into_iter().find(|i| !i.is_supported()) {
        let o = run_with(missing.name(), &["check"]);
        assert_eq!(o.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&o.stderr).contains("a level this CPU does not have"));
    }
}

// --- optimize -------------------------------------------------------------------------

#[test]
fn optimize_improves_the_start_and_saves_its_optimum() {
    let dir = tmp("optimize");
    let saved = dir.join("best.ron");
    let args = [
        "optimize",
        "--vary",
        "SE.on_s=0.19:0.21,EE.on_s",
        "--max-evals",
        "16",
        "--threads",
        "1",
        "--quiet",
    ];
    let v: Value = serde_json::from_str(
        ok(&[
            &args[..],
            &["--json", "--save-spec", saved.to_str().unwrap()],
        ]
        .concat())
        .trim(),
    )
    .unwrap();
    // The start is the spec's schedule: `throw`'s optimal throw, to the bit.
    let optimal = json(&["throw", "--json"]);
    assert_eq!(v["start_range_m"], optimal["range_m"]);
    assert_eq!(v["start_x"], serde_json::json!([0.2, 0.28]));
    let (start, fin) = (num(&v["start_range_m"]), num(&v["final_range_m"]));
    assert!(fin >= start, "{fin} < {start}");
    assert!((num(&v["improvement_m"]) - (fin - start)).abs() < 1e-12);
    assert!((num(&v["improvement_percent"]) - 100.0 * (fin - start) / start).abs() < 1e-9);
    assert_eq!(v["final"]["range_m"], v["final_range_m"]);
    assert_eq!(v["acceptable"], true);
    assert_eq!(v["final"]["acceptable"], true);
    assert!(v["evaluations"].as_u64().unwrap() <= 16);
    let x: Vec<f64> = v["final_x"].as_array().unwrap().iter().map(num).collect();
    assert!((0.19..=0.21).contains(&x[0]), "{x:?}");
    let names: Vec<&str> = v["variables"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["SE.on_s", "EE.on_s"]);
    let sched = v["final_schedule"].as_array().unwrap();
    assert_eq!(sched[0], format!("SE from {:.4}", x[0]));
    assert_eq!(sched[2], format!("EE from {:.4}", x[1]));
    // The saved spec throws the optimum.
    let again = json(&["throw", "--json", "--spec", saved.to_str().unwrap()]);
    assert_eq!(again["range_m"], v["final_range_m"]);
    assert_eq!(again["release_time_s"], v["release_time_s"]);
    // The text says the same.
    let text = ok(&args);
    let range = words(line_of(&text, "range"));
    assert_eq!(range[1], format!("{start:.4}"));
    assert_eq!(range[4], format!("{fin:.4}"));
    assert!(line_of(&text, "acceptable").ends_with("yes -> yes"));
    let se = words(line_of(&text, "SE.on_s"));
    assert_eq!((se[1], se[2]), ("0.2000", format!("{:.4}", x[0]).as_str()));
    assert!(line_of(&text, "search").contains(&format!("{} throws evaluated", v["evaluations"])));
}

#[test]
fn optimize_by_gradient_reports_its_gradients_hops_and_cost() {
    let args = [
        "optimize",
        "--search",
        "gradient",
        "--vary",
        "SE.on_s,EE.on_s",
        "--rtol",
        "1e-6",
        "--hops",
        "1",
        "--quiet",
    ];
    let v = json(&[&args[..], &["--json"]].concat());
    assert_eq!(v["search"], "gradient");
    assert_eq!(v["constraints"], "limits as constraints");
    assert_eq!(v["acceptable"], true);
    assert!(num(&v["final_range_m"]) >= num(&v["start_range_m"]));
    let (throws, gradients) = (
        v["evaluations"].as_u64().unwrap(),
        v["gradients"].as_u64().unwrap(),
    );
    assert!(
        gradients >= 1 && throws >= gradients,
        "{throws} throws, {gradients} gradients"
    );
    assert_eq!(v["hops"], 1);
    assert_eq!(v["hop_ranges_m"].as_array().unwrap().len(), 1);
    assert_eq!(v["cost"]["gradient_throws"], v["gradients"]);
    // A differentiated throw costs more than a plain one.
    assert!(num(&v["throw_equivalents"]) > (throws + gradients) as f64);
    let text = ok(&args);
    let search = line_of(&text, "search");
    assert!(
        search.contains(&format!(
            "gradient: {throws} throws and {gradients} gradients"
        )),
        "{search}"
    );
    assert!(line_of(&text, "integrator").ends_with("limits as constraints"));
    // What the gradient search cannot take is refused, with why.
    for (extra, why) in [
        (
            &["--vary", "set:muscles.SE.mmax_nm=70:90"][..],
            "the gradient search differentiates on and off times only",
        ),
        (
            &["--penalty", "10"][..],
            "--penalty ranks Nelder-Mead's unacceptable throws",
        ),
        (
            &["--limit-samples", "10"][..],
            "checks the limits at the 1 ms samples",
        ),
    ] {
        let err = fails_in(
            root(),
            &[&["optimize", "--search", "gradient", "--quiet"][..], extra].concat(),
        );
        assert!(err.contains(why), "{extra:?}: {err}");
    }
}

#[test]
fn optimize_by_cma_es_runs_whole_generations_in_lanes() {
    let args = [
        "optimize",
        "--search",
        "cma-es",
        "--vary",
        "SE.on_s,EE.on_s",
        "--rtol",
        "1e-6",
        "--max-evals",
        "40",
        "--quiet",
        "--json",
    ];
    let v = json(&args);
    assert_eq!(v["search"], "cma-es");
    assert_eq!(v["acceptable"], true);
    // The start and two generations of 16 fit in 40 throws; a third would not.
    assert_eq!(
        (v["evaluations"].as_u64(), v["iterations"].as_u64()),
        (Some(33), Some(2))
    );
    assert_eq!(v["stop"], "Budget");
    assert!(num(&v["final_range_m"]) >= num(&v["start_range_m"]));
    let err = fails_in(
        root(),
        &[
            "optimize",
            "--search",
            "cma-es",
            "--population",
            "12",
            "--quiet",
        ],
    );
    assert!(
        err.contains("--population 12: must be a multiple of the lane width, 8"),
        "{err}"
    );
}

#[test]
fn optimize_from_batch_starts_at_the_batch_s_best() {
    let dir = tmp("from-batch");
    let exp = small(&dir);
    let csv = dir.join("small.csv");
    let said = ok(&[
        "batch",
        exp.to_str().unwrap(),
        "--quiet",
        "--out",
        csv.to_str().unwrap(),
    ]);
    // "best acceptable throw: #7, range 15.096 m, ..."
    let best = words(line_of(&said, "best acceptable throw"));
    let index = best[3].trim_end_matches(',');
    let row: Vec<String> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .find(|l| l.starts_with(&format!("{},", &index[1..])))
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let v = json(&[
        "optimize",
        "--from-batch",
        csv.to_str().unwrap(),
        "--experiment",
        exp.to_str().unwrap(),
        "--vary",
        "SE.on_s,EE.on_s",
        "--max-evals",
        "10",
        "--threads",
        "1",
        "--quiet",
        "--json",
    ]);
    let from = v["start_from"].as_str().unwrap();
    assert!(
        from.contains(&format!("{} ({index}, ", csv.display())),
        "{from}"
    );
    // The start is that row's throw: its onsets, its range (at optimize's rtol 1e-8
    // rather than the batch's 1e-6), the batch's shorter throw.
    let start_x: Vec<f64> = v["start_x"].as_array().unwrap().iter().map(num).collect();
    assert_eq!(
        start_x,
        [
            row[1].parse::<f64>().unwrap(),
            row[2].parse::<f64>().unwrap()
        ]
    );
    let batch_range: f64 = row[7].parse().unwrap();
    assert!((num(&v["start_range_m"]) - batch_range).abs() < 1e-3);
    let sched = v["start_schedule"].as_array().unwrap();
    let we_on: f64 = row[3].parse().unwrap();
    let we_off = we_on + row[4].parse::<f64>().unwrap();
    assert_eq!(sched[5], format!("WE {we_on:.4}-{we_off:.4}"));
    assert_eq!(
        num(&v["final"]["release_time_s"]),
        num(&v["release_time_s"])
    );
    assert!(num(&v["final_range_m"]) >= num(&v["start_range_m"]));
    assert!(v["final"]["release_time_s"].as_f64().unwrap() <= 0.42);
}

// --- a throw cut short ----------------------------------------------------------------

/// Stopped at 0.390 s, 11 ms before the optimal throw's release, the range is still
/// rising: the release is the last sample, and every output says so.
#[test]
fn a_throw_cut_short_says_it_released_at_the_end() {
    let args = ["throw", "--set", "throw.end_time_s=0.39"];
    let v = json(&[&args[..], &["--json"]].concat());
    assert_eq!(v["release_at_end"], true);
    assert_eq!(num(&v["release_time_s"]), 0.39);
    let text = ok(&args);
    assert_eq!(
        line_of(&text, "release"),
        "release     0.390 s  (at the end of the throw: the range may still have been rising)"
    );
    let whole = json(&["throw", "--json"]);
    assert_eq!(whole["release_at_end"], false);
    assert!(num(&v["range_m"]) < num(&whole["range_m"]));
    // In a batch's CSV: the last column.
    let dir = tmp("at-end");
    let exp = dir.join("short.ron");
    std::fs::write(
        &exp,
        r#"Experiment(
            name: "short",
            grid: [List(var: "set:throw.end_time_s", values: [0.39, 0.6])],
            solver: (method: "rodas5p", rtol: 1e-8),
        )"#,
    )
    .unwrap();
    let csv = dir.join("short.csv");
    ok(&[
        "batch",
        exp.to_str().unwrap(),
        "--quiet",
        "--out",
        csv.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.lines().next().unwrap().ends_with(",release_at_end"));
    let last: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap())
        .collect();
    assert_eq!(last, ["true", "false"]);
    // The same numbers as `throw`.
    let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    assert!(same_double(
        row[4].parse::<f64>().unwrap(),
        num(&v["range_m"])
    ));
}

#[test]
fn throw_gradient_reports_d_range_by_the_experiment_files_keys() {
    let plain = json(&["throw", "--json", "--rtol", "1e-6"]);
    let v = json(&["throw", "--json", "--rtol", "1e-6", "--gradient"]);
    // The throw itself is unchanged by asking for its gradient.
    assert_eq!(
        num(&v["range_m"]).to_bits(),
        num(&plain["range_m"]).to_bits()
    );
    let g = v["gradient"].as_object().expect("a gradient object");
    let mut keys: Vec<&str> = g.keys().map(|k| k.as_str()).collect();
    keys.sort_unstable();
    assert_eq!(
        keys,
        [
            "EE.on_s", "EF.off_s", "EF.on_s", "SE.on_s", "SF.off_s", "SF.on_s", "WE.off_s",
            "WE.on_s", "WF.on_s"
        ]
    );
    for key in &keys {
        assert!(num(&g[*key]).is_finite(), "{key}: {}", g[*key]);
    }
    // The onsets at t = 0 can only move later: their derivatives are one-sided.
    assert_eq!(
        v["gradient_one_sided"],
        serde_json::json!(["SF.on_s", "EF.on_s"])
    );
    assert!(v["gradient_not_differentiable"]
        .as_object()
        .unwrap()
        .is_empty());
    // A margin per Table M3 limit (3 joints × 2 angles, 6 torques), with a derivative per
    // time.
    let margins = v["limit_margins"].as_array().unwrap();
    assert_eq!(margins.len(), 12);
    assert_eq!(margins[0]["limit"], "shoulder min_angle_rad");
    assert_eq!(margins[0]["gradient"].as_object().unwrap().len(), 9);
    // The text names the same numbers.
    let text = ok(&["throw", "--rtol", "1e-6", "--gradient"]);
    let se = line_of(&text, "SE.on_s");
    assert_eq!(words(se)[2], format!("{:+.3}", num(&g["SE.on_s"])));
}

#[test]
fn throw_wrt_adds_spec_numbers_to_the_gradient_by_their_paths() {
    let v = json(&[
        "throw",
        "--json",
        "--rtol",
        "1e-6",
        "--wrt",
        "muscles.SE.mmax_nm",
        "--wrt",
        "muscles.EE.sexm_deg",
    ]);
    // --wrt implies --gradient: the times are there too, and the numbers by their paths.
    let g = v["gradient"].as_object().expect("a gradient object");
    assert_eq!(g.len(), 11);
    let mmax = num(&g["muscles.SE.mmax_nm"]);
    assert!(mmax > 0.0, "a stronger SE throws further: {mmax}");
    assert!(num(&g["muscles.EE.sexm_deg"]).is_finite());
    // Each margin's derivatives by the same keys.
    let margins = v["limit_margins"].as_array().unwrap();
    assert_eq!(margins[6]["limit"], "SE torque_limit_nm");
    assert_eq!(margins[6]["gradient"].as_object().unwrap().len(), 11);
    assert!(num(&margins[6]["gradient"]["muscles.SE.mmax_nm"]).is_finite());
    // The text has a row per number, with its value.
    let text = ok(&[
        "throw",
        "--rtol",
        "1e-6",
        "--wrt",
        "muscles.SE.mmax_nm",
        "--wrt",
        "muscles.EE.sexm_deg",
    ]);
    let row = words(line_of(&text, "muscles.SE.mmax_nm"));
    assert_eq!(row[1], "80.0000");
    assert_eq!(row[2], format!("{mmax:+.6}"));
    // Every refusal at once, each with its reason.
    let err = fails_in(
        root(),
        &[
            "throw",
            "--wrt",
            "segments.forearm.length_m",
            "--wrt",
            "muscles.SE.foo",
        ],
    );
    assert!(
        err.contains(
            "--wrt segments.forearm.length_m: it also changes the release's kinematics (segment \
             lengths, ball, gravity, landing plane), which the gradient holds fixed"
        ),
        "{err}"
    );
    assert!(err.contains("--wrt muscles.SE.foo: no field foo"), "{err}");
}
