//! Helpers shared by the end-to-end tests: paths, the test Python, the beeline binary.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A file of the real sample recordings in ../shared/data; a missing one fails the test
/// with a message (never a silent pass).
pub fn shared_sample(name: &str) -> PathBuf {
    let path = repo_root().join("../shared/data").join(name);
    assert!(
        path.exists(),
        "{} is missing: the real sample recordings live in ../shared/data beside the repository",
        path.display()
    );
    path
}

/// The test Python (`$BEELINE_PYTHON`, default `<repo>/.venv/bin/python`) if it can
/// import `modules`; `None` (after a loud SKIP line) only with BEELINE_ALLOW_MISSING_PY=1,
/// otherwise the test fails saying how to set it up.
pub fn python(test: &str, modules: &str) -> Option<PathBuf> {
    let python = std::env::var_os("BEELINE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"));
    let works = Command::new(&python)
        .args(["-c", &format!("import {modules}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if works {
        return Some(python);
    }
    if std::env::var("BEELINE_ALLOW_MISSING_PY").as_deref() == Ok("1") {
        eprintln!(
            "\n******** SKIP {test}: {} cannot import {modules} (BEELINE_ALLOW_MISSING_PY=1) ********\n",
            python.display()
        );
        return None;
    }
    panic!(
        "{} cannot import {modules}. Set up the test Python with the README's test command \
         (tools/test-all), or point BEELINE_PYTHON at one; BEELINE_ALLOW_MISSING_PY=1 skips.",
        python.display()
    );
}

/// Simulates the short session the end-to-end tests share (small preset, seed 1, 1.5 s of
/// measurement) into `out`, failing the test with beeline's output if it cannot.
pub fn simulate_short_session(out: &Path) {
    let out = out.to_str().expect("a UTF-8 temporary path");
    beeline(&[
        "sim",
        "--seed",
        "1",
        "--preset",
        "small",
        "--duration",
        "1.5",
        "--out",
        out,
    ]);
}

/// Runs `beeline ARGS` and returns its output, failing the test (with stderr) on a
/// non-zero exit.
pub fn beeline(args: &[&str]) -> Output {
    let output = beeline_unchecked(args, &[]);
    assert!(
        output.status.success(),
        "beeline {args:?} failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// Runs `beeline ARGS` with extra environment variables, whatever its exit status.
pub fn beeline_unchecked(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_beeline"));
    command.args(args);
    for (name, value) in env {
        command.env(name, value);
    }
    command.output().expect("cannot run the beeline binary")
}

/// The bytes of every file under `dir`, by path relative to it, sorted.
pub fn tree_bytes(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(current) = stack.pop() {
        for entry in std::fs::read_dir(&current).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let relative = path.strip_prefix(dir).unwrap().to_path_buf();
                files.push((relative, std::fs::read(&path).unwrap()));
            }
        }
    }
    files.sort();
    files
}
