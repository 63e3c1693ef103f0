//! Every URDF of example-robot-data 6.0.0 that Pinocchio 4.1 loads, fixed and floating,
//! loads here and agrees with Pinocchio to 1e-9 relative (to the largest entry of each
//! quantity; for h, g and RNEA at least the mass matrix's, for the COM Jacobian at least
//! the COM's) on 3 random states: mass matrix,
//! h, g, RNEA, centre of mass and its Jacobian (Pinocchio's fixed-base convention,
//! [`ComConvention::MovingBodies`]), one frame's placement and Jacobian.
//!
//! The reference values are committed (`fixtures/corpus`, from
//! `tools/pinocchio/gen_corpus.py`); the URDFs are not (each has its own licence): the
//! test setup fetches them from PyPI with `tools/pinocchio/fetch_corpus.sh` into
//! `target/corpus/robots` (or reads `WBC_CORPUS`). The table it prints is
//! `docs/corpus.md`'s; it is also written to `target/corpus/table.md`.

#![allow(clippy::needless_range_loop)]

mod common;

use common::fixture;
use controller::model::{
    com, dynamics, kinematics, BaseKind, ComConvention, Data, Model, ModelWarning,
};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Relative tolerance: |ours − Pinocchio|∞ ≤ TOL · |Pinocchio|∞, per quantity and state.
const TOL: f64 = 1e-9;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The corpus folder, fetched if absent (needs python3 with pip and PyPI); once per run,
/// however many tests ask at the same time.
fn corpus() -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(fetch_corpus).clone()
}

fn fetch_corpus() -> PathBuf {
    if let Ok(dir) = std::env::var("WBC_CORPUS") {
        return PathBuf::from(dir);
    }
    let dir = repo().join("target/corpus/robots");
    if !dir.join(".complete").exists() {
        let status = std::process::Command::new("bash")
            .arg(repo().join("tools/pinocchio/fetch_corpus.sh"))
            .status()
            .expect("running tools/pinocchio/fetch_corpus.sh");
        assert!(
            status.success(),
            "tools/pinocchio/fetch_corpus.sh failed ({status}): the corpus test needs \
             example-robot-data 6.0.0 from PyPI (or WBC_CORPUS=<its robots/ folder>)"
        );
    }
    dir
}

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn matf(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().expect("array").iter().map(vecf).collect()
}

fn max_abs(a: &[f64]) -> f64 {
    a.iter().map(|x| x.abs()).fold(0.0, f64::max)
}

/// The worst relative error of one case and what it was in.
#[derive(Default)]
struct Worst {
    err: f64,
    what: String,
}

impl Worst {
    /// |ours − reference|∞ / max(|reference|∞, floor).
    fn check(&mut self, what: &str, ours: &[f64], reference: &[f64], floor: f64) {
        assert_eq!(ours.len(), reference.len(), "{what}: length");
        let diff = ours
            .iter()
            .zip(reference)
            .map(|(x, y)| (x - y).abs())
            .fold(
                0.0,
                |a: f64, b| if b.is_nan() { f64::NAN } else { a.max(b) },
            );
        let scale = max_abs(reference).max(floor).max(f64::MIN_POSITIVE);
        let rel = diff / scale;
        if rel.is_nan() || rel > self.err || (self.what.is_empty() && rel == 0.0) {
            self.err = if rel.is_nan() { f64::INFINITY } else { rel };
            self.what = what.to_string();
        }
    }
}

/// Loads and compares one case; Err: our loader refused.
fn run_case(urdf: &Path, floating: bool, fix: &Value) -> Result<(usize, Worst, String), String> {
    let base = if floating {
        BaseKind::Floating
    } else {
        BaseKind::Fixed
    };
    let mut model = Model::from_urdf_file(urdf, base).map_err(|e| e.to_string())?;
    model.com_convention = ComConvention::MovingBodies;
    let nv = model.nv;
    let mut w = Worst::default();
    if nv != fix["nv"].as_u64().unwrap_or(u64::MAX) as usize {
        return Err(format!("nv {nv}, Pinocchio {}", fix["nv"]));
    }
    let mass = fix["mass"].as_f64().expect("mass");
    w.check("mass", &[model.total_mass], &[mass], 0.0);
    // Our index of Pinocchio's velocity (and angle) index.
    let bv = model.base_nv();
    let bq = model.nq - model.joint_names.len();
    let mut perm: Vec<usize> = (0..bv).collect();
    for name in fix["joint_names"].as_array().expect("joint_names") {
        let name = name.as_str().expect("joint name");
        let j = model
            .joint_index(name)
            .ok_or_else(|| format!("no joint '{name}'"))?;
        perm.push(bv + j);
    }
    let to_ours = |x: &[f64], base: usize, offset: usize| {
        let mut out = vec![0.0; x.len()];
        out[..base].copy_from_slice(&x[..base]);
        for (i, &p) in perm.iter().enumerate().skip(bv) {
            out[p - bv + offset] = x[i - bv + base];
        }
        out
    };
    let frame = fix["frame"].as_str().expect("frame");
    let fid = model
        .frame_id(frame)
        .ok_or_else(|| format!("no frame '{frame}'"))?;
    let mut data = Data::new(&model);
    let mut jac = nalgebra::DMatrix::zeros(6, nv);
    for (s, sample) in fix["samples"]
        .as_array()
        .expect("samples")
        .iter()
        .enumerate()
    {
        let q = to_ours(&vecf(&sample["q"]), bq, bq);
        let v = to_ours(&vecf(&sample["v"]), bv, bv);
        let a = to_ours(&vecf(&sample["a"]), bv, bv);
        // Pinocchio's rows and columns in our order.
        let cols = |m: &[Vec<f64>]| -> Vec<f64> {
            m.iter().flat_map(|row| to_ours(row, bv, bv)).collect()
        };
        let m_ref = {
            let m = matf(&sample["mass_matrix"]);
            let mut rows = vec![Vec::new(); nv];
            for (i, &p) in perm.iter().enumerate() {
                rows[p] = to_ours(&m[i], bv, bv);
            }
            rows.concat()
        };
        let m_ours: Vec<f64> = {
            let m = dynamics::crba(&model, &mut data, &q);
            (0..nv)
                .flat_map(|i| (0..nv).map(move |j| (i, j)))
                .map(|(i, j)| m[(i, j)])
                .collect()
        };
        let force = max_abs(&m_ref);
        w.check(&format!("#{s} mass matrix"), &m_ours, &m_ref, 0.0);
        let ours = dynamics::rnea(&model, &mut data, &q, &v, &a).to_vec();
        w.check(
            &format!("#{s} rnea"),
            &ours,
            &to_ours(&vecf(&sample["rnea"]), bv, bv),
            force,
        );
        let ours = dynamics::nonlinear_effects(&model, &mut data, &q, &v).to_vec();
        w.check(
            &format!("#{s} h"),
            &ours,
            &to_ours(&vecf(&sample["nonlinear_effects"]), bv, bv),
            force,
        );
        let ours = dynamics::gravity(&model, &mut data, &q).to_vec();
        w.check(
            &format!("#{s} g"),
            &ours,
            &to_ours(&vecf(&sample["gravity"]), bv, bv),
            force,
        );
        if !sample["com"].is_null() {
            com::com_jacobian(&model, &mut data, &q);
            w.check(
                &format!("#{s} com"),
                data.com.as_slice(),
                &vecf(&sample["com"]),
                0.0,
            );
            let ours: Vec<f64> = (0..3)
                .flat_map(|r| (0..nv).map(move |j| (r, j)))
                .map(|(r, j)| data.com_jacobian[(r, j)])
                .collect();
            // Lever arms: relative to the COM's distance from the origin at least
            // (a quadrotor's rotors spin about their own COM: a zero Jacobian).
            w.check(
                &format!("#{s} com jacobian"),
                &ours,
                &cols(&matf(&sample["com_jacobian"])),
                max_abs(&vecf(&sample["com"])),
            );
        }
        kinematics::joint_jacobians(&model, &mut data, &q);
        let x = kinematics::frame_placement(&model, &data, fid);
        w.check(
            &format!("#{s} {frame} position"),
            x.trans.as_slice(),
            &vecf(&sample["frame_position"]),
            0.0,
        );
        let rot: Vec<f64> = (0..3)
            .flat_map(|r| (0..3).map(move |k| (r, k)))
            .map(|(r, k)| x.rot[(r, k)])
            .collect();
        w.check(
            &format!("#{s} {frame} rotation"),
            &rot,
            &matf(&sample["frame_rotation"]).concat(),
            0.0,
        );
        if nv > 0 {
            kinematics::frame_jacobian(&model, &data, fid, jac.view_mut((0, 0), (6, nv)));
            let ours: Vec<f64> = (0..6)
                .flat_map(|r| (0..nv).map(move |j| (r, j)))
                .map(|(r, j)| jac[(r, j)])
                .collect();
            w.check(
                &format!("#{s} {frame} jacobian"),
                &ours,
                &cols(&matf(&sample["frame_jacobian"])),
                0.0,
            );
        }
    }
    let warnings = model
        .warnings
        .iter()
        .map(|w| match w {
            ModelWarning::TriangleInequality { link, .. } => format!("triangle inequality: {link}"),
            ModelWarning::NegativeMoment { link, .. } => format!("negative moment: {link}"),
            ModelWarning::SingularMassMatrix { velocities } => {
                format!(
                    "singular mass matrix: {}",
                    first_few(&velocities.replace('\'', ""))
                )
            }
        })
        .collect::<Vec<_>>()
        .join("; ");
    Ok((nv, w, warnings))
}

/// A comma-separated list cut to its first three items and a count of the rest.
fn first_few(list: &str) -> String {
    let items: Vec<&str> = list.split(", ").collect();
    match items.len() {
        0..=3 => list.to_string(),
        n => format!("{} and {} more", items[..3].join(", "), n - 3),
    }
}

#[test]
fn example_robot_data_corpus_matches_pinocchio() {
    let robots = corpus();
    let index: Value = serde_json::from_str(
        &std::fs::read_to_string(fixture("corpus/index.json")).expect("corpus/index.json"),
    )
    .expect("index.json");
    let mut table = String::from(
        "| URDF (example-robot-data 6.0.0) | base | nv | loaded | max relative error | in | loader warnings |\n\
         | --- | --- | ---: | --- | ---: | --- | --- |\n",
    );
    let mut failures = Vec::new();
    let (mut cases, mut loaded) = (0, 0);
    for entry in index["urdfs"].as_array().expect("urdfs") {
        let rel = entry["path"].as_str().expect("path");
        let urdf = robots.join(rel);
        for (key, floating) in [("fixed", false), ("floating", true)] {
            let e = &entry[key];
            if let Some(why) = e["refused"].as_str() {
                // Pinocchio refuses it; so must we, or at least not panic.
                let base = if floating {
                    BaseKind::Floating
                } else {
                    BaseKind::Fixed
                };
                let ours = Model::from_urdf_file(&urdf, base);
                table.push_str(&format!(
                    "| {rel} | {key} | | Pinocchio refuses ({}); ours: {} | | | |\n",
                    why.replace(robots.to_str().unwrap_or(""), "")
                        .replace("target/corpus/robots/", ""),
                    match ours {
                        Ok(_) => "loads".to_string(),
                        Err(e) => format!("`{e}`"),
                    }
                ));
                continue;
            }
            cases += 1;
            let name = e["case"].as_str().expect("case");
            let fix: Value = serde_json::from_str(
                &std::fs::read_to_string(fixture(&format!("corpus/{name}.json")))
                    .expect("case file"),
            )
            .expect("case json");
            match run_case(&urdf, floating, &fix) {
                Ok((nv, w, warnings)) => {
                    loaded += 1;
                    let ok = w.err <= TOL;
                    table.push_str(&format!(
                        "| {rel} | {key} | {nv} | yes | {:.1e} | {} | {warnings} |\n",
                        w.err, w.what
                    ));
                    if !ok {
                        failures.push(format!("{rel} {key}: {} off by {:.3e}", w.what, w.err));
                    }
                }
                Err(why) => {
                    table.push_str(&format!(
                        "| {rel} | {key} | | **refused**: `{why}` | | | |\n"
                    ));
                    failures.push(format!("{rel} {key}: refused: {why}"));
                }
            }
        }
    }
    table.push_str(&format!(
        "\n{loaded} of the {cases} models Pinocchio loads load here; {} disagree beyond {TOL:e}.\n",
        failures.len() - (cases - loaded)
    ));
    println!("{table}");
    let _ = std::fs::write(repo().join("target/corpus/table.md"), &table);
    assert!(
        failures.is_empty(),
        "{} of {cases} cases fail:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert_eq!(cases, 136, "the corpus has 136 models Pinocchio loads");
}

/// `wbc-controller --urdf F`, no other flag, until its handshake times out: its stderr.
fn controller_on(urdf: &Path, tag: &str) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_wbc-controller"))
        .arg("--urdf")
        .arg(urdf)
        .args(["--domain", &format!("corpus_{tag}_{}", std::process::id())])
        .args(["--handshake-timeout-s", "0.2", "--no-mlock"])
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .expect("running wbc-controller");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A corpus arm and a corpus humanoid run with no behavior written: the arm is welded and
/// holds (joint limits | posture), Talos floats and stands on its sole links.
#[test]
fn wbc_controller_picks_a_default_for_corpus_robots() {
    let robots = corpus();
    let err = controller_on(&robots.join("panda_description/urdf/panda.urdf"), "panda");
    assert!(err.contains("welded to the world"), "{err}");
    assert!(err.contains("no --behavior given: running 'hold'"), "{err}");
    assert!(err.contains("robot 'panda' (9 joints)"), "{err}");
    let err = controller_on(
        &robots.join("talos_data/robots/talos_reduced.urdf"),
        "talos",
    );
    assert!(err.contains("a floating base, standing on"), "{err}");
    assert!(
        err.contains("running 'stand' (supports left_sole_link, right_sole_link"),
        "{err}"
    );
    assert!(err.contains("waiting for a driver"), "{err}");
}
