//! Our Umeyama similarity against an independent numpy implementation
//! (tests/python/umeyama_reference.py) on random similarity transforms of random marker
//! sets with noise: both must give the same least-squares answer.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may unwrap

mod common;

use std::io::Write;
use std::process::{Command, Stdio};

use nalgebra::{Rotation3, Vector3};
use registration::core::similarity::umeyama;

/// Agreement of two double-precision least-squares solutions of well-conditioned
/// problems (marker spreads of 0.1-1 m): rounding differences are ~1e-14; 1e-9 is the
/// issue's bound.
const AGREEMENT_TOLERANCE: f64 = 1e-9;
/// Random cases: point counts 3..=12, scales 0.2..5, any rotation, noise up to 1 cm.
const CASES: usize = 200;

/// A small deterministic generator (SplitMix64), so the cases are the same every run.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }

    fn vector(&mut self, half_width: f64) -> Vector3<f64> {
        Vector3::new(
            self.range(-half_width, half_width),
            self.range(-half_width, half_width),
            self.range(-half_width, half_width),
        )
    }
}

#[test]
fn umeyama_matches_an_independent_numpy_implementation() {
    let Some(python) = common::python(
        "umeyama_matches_an_independent_numpy_implementation",
        "numpy",
    ) else {
        return;
    };
    let mut rng = SplitMix(20261213);
    let mut cases = Vec::new();
    for _ in 0..CASES {
        let n = 3 + (rng.next() * 10.0) as usize;
        let spread = rng.range(0.1, 1.0);
        let source: Vec<Vector3<f64>> = (0..n)
            .map(|_| rng.vector(spread) + Vector3::new(0.0, 0.0, 1.0))
            .collect();
        let axis = rng.vector(1.0);
        let rotation = Rotation3::new(axis.normalize() * rng.range(-3.1, 3.1));
        let scale = rng.range(0.2, 5.0);
        let translation = rng.vector(3.0);
        let noise = rng.range(0.0, 0.01);
        let destination: Vec<Vector3<f64>> = source
            .iter()
            .map(|p| scale * (rotation * p) + translation + rng.vector(noise))
            .collect();
        cases.push((source, destination));
    }
    let json: Vec<serde_json::Value> = cases
        .iter()
        .map(|(s, d)| {
            let rows = |v: &[Vector3<f64>]| -> Vec<[f64; 3]> {
                v.iter().map(|p| [p.x, p.y, p.z]).collect()
            };
            serde_json::json!({"source": rows(s), "destination": rows(d)})
        })
        .collect();
    let mut child = Command::new(python)
        .arg(common::repo_root().join("tests/python/umeyama_reference.py"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&json).unwrap().as_bytes())
        .unwrap();
    let output = child.wait_with_output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let answers: Vec<serde_json::Value> = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(answers.len(), cases.len());
    for (i, ((source, destination), reference)) in cases.iter().zip(&answers).enumerate() {
        let ours = umeyama(source, destination).unwrap();
        let scale = reference["scale"].as_f64().unwrap();
        assert!(
            (ours.scale - scale).abs() < AGREEMENT_TOLERANCE * scale,
            "case {i}: scale {} vs {scale}",
            ours.scale
        );
        for r in 0..3 {
            for c in 0..3 {
                let theirs = reference["rotation"][r][c].as_f64().unwrap();
                assert!(
                    (ours.rotation[(r, c)] - theirs).abs() < AGREEMENT_TOLERANCE,
                    "case {i}: rotation[{r}][{c}] {} vs {theirs}",
                    ours.rotation[(r, c)]
                );
            }
            let theirs = reference["translation"][r].as_f64().unwrap();
            assert!(
                (ours.translation[r] - theirs).abs() < AGREEMENT_TOLERANCE,
                "case {i}: translation[{r}] {} vs {theirs}",
                ours.translation[r]
            );
        }
    }
}
