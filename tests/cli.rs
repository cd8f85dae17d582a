//! The `throwsim` binary as a user runs it: `throw`'s text and JSON agree, `--out` writes
//! what it says, and bad arguments are refused with exit code 2 and a message that names
//! them.

use std::path::PathBuf;
use std::process::{Command, Output};

fn throwsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_throwsim"))
        .args(args)
        .output()
        .expect("the throwsim binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).expect("UTF-8 output")
}

/// The number after `label` on the summary line that starts with it.
fn summary_number(text: &str, label: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with(label))
        .unwrap_or_else(|| panic!("no `{label}` line in\n{text}"));
    line.trim_start()[label.len()..]
        .split_whitespace()
        .next()
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no number on {line:?}"))
}

#[test]
fn json_agrees_with_the_text_summary() {
    let text = throwsim(&["throw"]);
    assert!(
        text.status.success(),
        "{}",
        String::from_utf8_lossy(&text.stderr)
    );
    let text = stdout(&text);
    let json = throwsim(&["throw", "--json"]);
    assert!(json.status.success());
    let v: serde_json::Value =
        serde_json::from_str(stdout(&json).trim()).expect("--json prints one JSON object");
    let release = v["release_time_s"].as_f64().unwrap();
    let range = v["range_m"].as_f64().unwrap();
    // The text rounds to 1 ms and 1 mm.
    assert!((summary_number(&text, "release") - release).abs() < 5e-4);
    assert!((summary_number(&text, "range") - range).abs() < 5e-4);
    for key in [
        "release_speed_m_s",
        "release_angle_deg",
        "acceptable",
        "violations",
        "joint_angles_rad",
        "joint_velocities_rad_s",
        "muscle_work",
        "segments_at_release",
        "energy_gain_j",
    ] {
        assert!(v.get(key).is_some(), "no key {key}");
    }
    // Positive work per muscle, in the text as in the JSON.
    let se = &v["muscle_work"][0];
    assert_eq!(se["muscle"], "SE");
    let positive = se["positive_j"].as_f64().unwrap();
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("SE   shoulder"))
        .expect("a work line for SE");
    let shown: f64 = line.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert!((shown - positive).abs() < 5e-3, "{line} vs {positive}");
    let hand = &v["segments_at_release"][2];
    assert_eq!(hand["segment"], "hand");
    assert!(
        hand["translational_ke_j"].as_f64().unwrap() > hand["rotational_ke_j"].as_f64().unwrap()
    );
}

#[test]
fn bad_arguments_exit_with_code_2_and_say_which() {
    for (args, needle) in [
        (vec!["throw", "--muscle", "XX=0.1"], "--muscle XX=0.1"),
        (vec!["throw", "--muscle", "SE=soon"], "--muscle SE=soon"),
        (vec!["throw", "--muscle", "SE"], "--muscle SE"),
        (
            vec!["throw", "--set", "muscles.SE.nope=1"],
            "--set muscles.SE.nope=1",
        ),
        (
            vec!["throw", "--set", "segments.forearm.mass_kg=heavy"],
            "--set segments.forearm.mass_kg=heavy",
        ),
        (vec!["throw", "--set", "muscles.SE.mmax_nm=-5"], "mmax_nm"),
        (vec!["throw", "--per-interval", "0"], "--per-interval"),
    ] {
        let o = throwsim(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: the message does not name {needle:?}:\n{err}"
        );
        assert!(o.stdout.is_empty(), "{args:?} printed a result");
    }
}

#[test]
fn out_writes_the_csv_the_summary_and_the_figures() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli-out");
    let _ = std::fs::remove_dir_all(&dir);
    let o = throwsim(&[
        "throw",
        "--json",
        "--per-interval",
        "2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(printed, saved);
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with("t_s,")
            && header.contains("ball_speed_m_s")
            && header.contains("SE_sec_torque_nm")
    );
    assert_eq!(
        csv.lines().count(),
        1 + 601,
        "a row every 1 ms from 0 to 0.6 s"
    );
    for stem in [
        "joint_torque_velocity",
        "segment_angular_velocity",
        "endpoint_velocity",
        "segment_energy",
        "muscle_work",
        "joint_power",
        "stick_figure",
    ] {
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png is not a PNG");
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.contains("<svg") && svg.contains("release"),
            "{stem}.svg"
        );
    }
    // An --out that cannot be a directory is bad input.
    let file = dir.join("summary.json");
    let o = throwsim(&["throw", "--out", file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--out"));
}
