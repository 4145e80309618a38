//! No `unsafe` in beeline's crates (issue 12, Security): every crate root of every
//! workspace member (src/lib.rs, src/main.rs, src/bin/*.rs) forbids `unsafe_code`, and
//! every member takes the workspace lints, whose `unsafe_code = "forbid"` covers its other
//! targets too (tests, benches, examples, which have crate roots of their own).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap (house rules)

mod common;

use std::path::{Path, PathBuf};

/// The `members` of the root Cargo.toml's `[workspace]`.
fn workspace_members(root: &Path) -> Vec<PathBuf> {
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let line = manifest
        .lines()
        .find(|l| l.trim_start().starts_with("members"))
        .expect("the root Cargo.toml lists its members on one line");
    let list = &line[line.find('[').unwrap() + 1..line.rfind(']').unwrap()];
    list.split(',')
        .map(|m| m.trim().trim_matches('"'))
        .filter(|m| !m.is_empty())
        .map(|m| root.join(m))
        .collect()
}

/// The crate roots of a package's library and binaries.
fn crate_roots(member: &Path) -> Vec<PathBuf> {
    let mut roots: Vec<PathBuf> = ["src/lib.rs", "src/main.rs"]
        .iter()
        .map(|r| member.join(r))
        .filter(|p| p.is_file())
        .collect();
    if let Ok(entries) = std::fs::read_dir(member.join("src/bin")) {
        for entry in entries {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "rs") {
                roots.push(path);
            }
        }
    }
    roots
}

/// Whether `source` has `#![forbid(unsafe_code)]` among its leading inner attributes
/// (before the first item: after doc comments, comments and other `#![...]`).
fn forbids_unsafe(source: &str) -> bool {
    for line in source.lines().map(str::trim) {
        if line.is_empty() || line.starts_with("//") {
            continue;
        }
        if line.starts_with("#![") {
            if line.replace(' ', "").starts_with("#![forbid(unsafe_code)]") {
                return true;
            }
            continue;
        }
        return false;
    }
    false
}

#[test]
fn the_attribute_check_tells_forbidden_from_absent() {
    assert!(forbids_unsafe(
        "//! Docs.\n#![allow(dead_code)]\n#![forbid(unsafe_code)]\nmod a;\n"
    ));
    assert!(!forbids_unsafe(
        "//! Docs.\nmod a;\n#![forbid(unsafe_code)]\n"
    ));
    assert!(!forbids_unsafe("#![deny(unsafe_code)]\nfn main() {}\n"));
    assert!(!forbids_unsafe(""));
}

#[test]
fn every_crate_root_forbids_unsafe_code() {
    let root = common::repo_root();
    let members = workspace_members(&root);
    assert!(
        members.len() >= 15,
        "only {} members found: {members:?}",
        members.len()
    );
    let mut missing = Vec::new();
    let mut checked = 0;
    for member in &members {
        let roots = crate_roots(member);
        assert!(!roots.is_empty(), "{} has no crate root", member.display());
        for file in roots {
            checked += 1;
            if !forbids_unsafe(&std::fs::read_to_string(&file).unwrap()) {
                missing.push(file.display().to_string());
            }
        }
    }
    assert!(
        missing.is_empty(),
        "crate roots without #![forbid(unsafe_code)]: {missing:?}"
    );
    assert!(checked >= members.len());
}

#[test]
fn every_member_takes_the_workspace_lints_that_forbid_unsafe_code() {
    let root = common::repo_root();
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let rust_lints = manifest
        .split("[workspace.lints.rust]")
        .nth(1)
        .expect("the root Cargo.toml has [workspace.lints.rust]");
    let section = rust_lints.split("\n[").next().unwrap();
    assert!(
        section
            .lines()
            .any(|l| l.replace(' ', "") == "unsafe_code=\"forbid\""),
        "[workspace.lints.rust] does not forbid unsafe_code:\n{section}"
    );
    for member in workspace_members(&root) {
        let text = std::fs::read_to_string(member.join("Cargo.toml")).unwrap();
        let lints = text
            .split("\n[lints]")
            .nth(1)
            .map(|s| s.split("\n[").next().unwrap_or(""));
        assert!(
            lints.is_some_and(|s| s.lines().any(|l| l.replace(' ', "") == "workspace=true")),
            "{}/Cargo.toml has no `[lints] workspace = true`",
            member.display()
        );
    }
}
