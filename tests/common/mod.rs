//! Helpers shared by the end-to-end tests.

use std::process::Command;

/// Runs the `ocp` binary in the repository root: (exit code, stdout, stderr).
pub fn ocp(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_ocp"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `ocp solve ARGS --json`, which must succeed: the parsed summary.
#[allow(dead_code)] // not every test crate solves
pub fn solve_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["solve"];
    all.extend_from_slice(args);
    all.push("--json");
    let (code, stdout, stderr) = ocp(&all);
    assert_eq!(code, 0, "exit {code}\n{stdout}\n{stderr}");
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

/// A fresh directory `<tmp>/ocp-NAME-<pid>` for one test's files.
#[allow(dead_code)] // not every test crate writes files
pub fn scratch_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("ocp-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
