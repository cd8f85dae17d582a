//! A batch killed with SIGKILL mid-run and rerun with the same command ends with the
//! same bytes as an uninterrupted run: nothing finished is lost or recomputed.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn throwsim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_throwsim"))
}

#[test]
fn killed_batch_resumes_to_identical_bytes() {
    let dir = std::env::temp_dir().join(format!("throwsim-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // 60 throws at a tight tolerance on one thread: long enough to be killed midway.
    let exp = dir.join("exp.ron");
    std::fs::write(
        &exp,
        r#"Experiment(
            name: "kill",
            grid: [
                Range(var: "SE.on_s", from: 0.15, to: 0.24, step: 0.01),
                List(var: "EE.on_s", values: [0.27, 0.28, 0.29]),
                List(var: "WF.on_s", values: [0.26, 0.27]),
            ],
            solver: (method: "rodas5p", rtol: 1e-9),
        )"#,
    )
    .unwrap();
    let run = |out: &Path| {
        let mut c = throwsim();
        c.args([
            "batch",
            exp.to_str().unwrap(),
            "--threads",
            "1",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        c
    };
    let whole = dir.join("whole.csv");
    assert!(run(&whole).status().unwrap().success());

    let cut = dir.join("cut.csv");
    let mut child = run(&cut).spawn().unwrap();
    // Kill it once some rows are on disk (or give up waiting and kill it anyway).
    let started = Instant::now();
    while started.elapsed() < Duration::from_secs(20) {
        let rows = std::fs::read_to_string(&cut)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if rows > 20 || child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.kill(); // SIGKILL on Unix
    let _ = child.wait();
    let partial = std::fs::read_to_string(&cut)
        .unwrap_or_default()
        .lines()
        .count();

    let out = run(&cut).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read(&cut).unwrap(),
        std::fs::read(&whole).unwrap(),
        "after a kill with {partial} lines written"
    );
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains("60 throws"), "{said}");
    std::fs::remove_dir_all(&dir).unwrap();
}
