//! Shared helpers of the controller's integration tests.
#![allow(dead_code)]

use controller::model::configuration::SplitMix64;
use controller::model::{builtin, BaseKind, Model};

/// The library's seeded generator, plus normals for the tests.
pub struct Rng(SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(SplitMix64::new(seed))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0.uniform()
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
    pub fn normals(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.normal()).collect()
    }
}

/// Path of a file under `controller/tests/fixtures`.
pub fn fixture(path: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(path)
}

/// The models every property test runs on: the built-in humanoid (fixed and floating),
/// the arm, and the two public humanoids (floating).
pub fn test_models() -> Vec<(&'static str, Model)> {
    let load = |p: &str| Model::from_urdf_file(&fixture(p), BaseKind::Floating).unwrap();
    vec![
        ("humanoid24_fixed", builtin::humanoid(BaseKind::Fixed)),
        ("humanoid24_floating", builtin::humanoid(BaseKind::Floating)),
        ("arm7", builtin::arm7()),
        ("g1_29dof", load("urdf/g1_29dof.urdf")),
        ("talos_full_v2", load("urdf/talos_full_v2.urdf")),
    ]
}

/// Largest absolute entry of a − b.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

pub fn max_abs(a: &[f64]) -> f64 {
    a.iter().map(|x| x.abs()).fold(0.0, f64::max)
}

/// ẍ of a level's rows for the joint acceleration `ddq`: J q̈ + J̇ v.
pub fn level_acc(h: &controller::control::Hierarchy, level: usize, ddq: &[f64]) -> Vec<f64> {
    let t = &h.tasks[level];
    (0..t.rows)
        .map(|r| {
            t.drift[r]
                + (0..ddq.len())
                    .map(|c| t.jacobian[(r, c)] * ddq[c])
                    .sum::<f64>()
        })
        .collect()
}
