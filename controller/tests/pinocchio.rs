//! Every algorithm against reference data from Pinocchio 4.1 (`tools/pinocchio/gen_fixtures.py`),
//! on the built-in humanoid (fixed and floating base), the arm, Unitree G1 and Talos.
//! Joints are matched by name: Pinocchio orders sibling joints by name, we keep URDF order.

#![allow(clippy::needless_range_loop)]

mod common;

use common::{fixture, max_abs};
use controller::model::{com, dynamics, kinematics, BaseKind, Data, Model};
use serde_json::Value;

/// Relative tolerance of every comparison: |ours − pinocchio| ≤ TOL · max(1, |pinocchio|∞).
const TOL: f64 = 1e-9;

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn matf(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vecf).collect()
}

struct Case {
    model: Model,
    fix: Value,
    /// Our velocity index of Pinocchio's velocity index.
    perm_v: Vec<usize>,
    /// Our configuration index of Pinocchio's configuration index.
    perm_q: Vec<usize>,
}

fn load(tag: &str) -> Case {
    let text = std::fs::read_to_string(fixture(&format!("pinocchio/{tag}.json"))).unwrap();
    let fix: Value = serde_json::from_str(&text).unwrap();
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let base = if fix["floating"].as_bool().unwrap() {
        BaseKind::Floating
    } else {
        BaseKind::Fixed
    };
    let model = Model::from_urdf_file(&repo.join(fix["urdf"].as_str().unwrap()), base).unwrap();
    assert_eq!(model.nq, fix["nq"].as_u64().unwrap() as usize, "{tag} nq");
    assert_eq!(model.nv, fix["nv"].as_u64().unwrap() as usize, "{tag} nv");
    let (bq, bv) = (model.nq - model.joint_names.len(), model.base_nv());
    let mut perm_q: Vec<usize> = (0..bq).collect();
    let mut perm_v: Vec<usize> = (0..bv).collect();
    for name in fix["joint_names"].as_array().unwrap() {
        let j = model.joint_index(name.as_str().unwrap()).unwrap();
        perm_q.push(bq + j);
        perm_v.push(bv + j);
    }
    Case {
        model,
        fix,
        perm_v,
        perm_q,
    }
}

impl Case {
    fn ours_q(&self, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; x.len()];
        for (i, &p) in self.perm_q.iter().enumerate() {
            out[p] = x[i];
        }
        out
    }
    fn ours_v(&self, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; x.len()];
        for (i, &p) in self.perm_v.iter().enumerate() {
            out[p] = x[i];
        }
        out
    }
    /// Rows × nv matrix from Pinocchio's column order to ours, flattened row-major.
    fn ours_cols(&self, m: &[Vec<f64>]) -> Vec<Vec<f64>> {
        m.iter().map(|row| self.ours_v(row)).collect()
    }
}

fn check(tag: &str, what: &str, ours: &[f64], reference: &[f64]) {
    let scale = max_abs(reference).max(1.0);
    let err = common::max_diff(ours, reference);
    assert!(
        err <= TOL * scale,
        "{tag}: {what} differs from Pinocchio by {err:.3e} (scale {scale:.3e})"
    );
}

fn run(tag: &str) {
    let c = load(tag);
    let model = &c.model;
    let nv = model.nv;
    let mut data = Data::new(model);
    let total = c.fix["total_mass"].as_f64().unwrap();
    assert!(
        (model.total_mass - total).abs() <= TOL * total,
        "{tag} mass"
    );
    for (s, sample) in c.fix["samples"].as_array().unwrap().iter().enumerate() {
        let tag = format!("{tag}#{s}");
        let q = c.ours_q(&vecf(&sample["q"]));
        let v = c.ours_v(&vecf(&sample["v"]));
        let a = c.ours_v(&vecf(&sample["a"]));
        let tau = c.ours_v(&vecf(&sample["tau"]));

        let rnea = dynamics::rnea(model, &mut data, &q, &v, &a).to_vec();
        check(&tag, "rnea", &rnea, &c.ours_v(&vecf(&sample["rnea"])));
        let nle = dynamics::nonlinear_effects(model, &mut data, &q, &v).to_vec();
        check(
            &tag,
            "h",
            &nle,
            &c.ours_v(&vecf(&sample["nonlinear_effects"])),
        );
        let g = dynamics::gravity(model, &mut data, &q).to_vec();
        check(&tag, "g", &g, &c.ours_v(&vecf(&sample["gravity"])));

        dynamics::crba(model, &mut data, &q);
        let m_ref = c.ours_cols(&matf(&sample["mass_matrix"]));
        let mut m_ours = vec![vec![0.0; nv]; nv];
        for &pi in &c.perm_v {
            m_ours[pi] = (0..nv).map(|j| data.mass_matrix[(pi, j)]).collect();
        }
        let mut m_ref_ours = vec![vec![0.0; nv]; nv];
        for (i, &pi) in c.perm_v.iter().enumerate() {
            m_ref_ours[pi] = m_ref[i].clone();
        }
        check(&tag, "A", &m_ours.concat(), &m_ref_ours.concat());

        let ddq = dynamics::forward_dynamics(model, &mut data, &q, &v, &tau).to_vec();
        check(
            &tag,
            "forward dynamics",
            &ddq,
            &c.ours_v(&vecf(&sample["aba"])),
        );

        // compute_all_terms must agree with the single-purpose algorithms.
        dynamics::compute_all_terms(model, &mut data, &q, &v);
        check(&tag, "all_terms h", data.nle.as_slice(), &nle);
        check(&tag, "all_terms g", data.gravity.as_slice(), &g);
        check(&tag, "com", data.com.as_slice(), &vecf(&sample["com"]));
        check(
            &tag,
            "com velocity",
            data.com_velocity.as_slice(),
            &vecf(&sample["com_velocity"]),
        );
        check(
            &tag,
            "com drift",
            data.com_drift.as_slice(),
            &vecf(&sample["com_drift"]),
        );
        let jc_ref = c.ours_cols(&matf(&sample["com_jacobian"]));
        for r in 0..3 {
            let row: Vec<f64> = (0..nv).map(|j| data.com_jacobian[(r, j)]).collect();
            check(&tag, "com jacobian", &row, &jc_ref[r]);
        }
        let mut jac = nalgebra::DMatrix::zeros(6, nv);
        for (name, f) in sample["frames"].as_object().unwrap() {
            let fid = model.frame_id(name).unwrap();
            let x = kinematics::frame_placement(model, &data, fid);
            check(
                &tag,
                &format!("{name} position"),
                x.trans.as_slice(),
                &vecf(&f["position"]),
            );
            let rot: Vec<f64> = (0..3)
                .flat_map(|r| (0..3).map(move |k| (r, k)))
                .map(|(r, k)| x.rot[(r, k)])
                .collect();
            check(
                &tag,
                &format!("{name} rotation"),
                &rot,
                &matf(&f["rotation"]).concat(),
            );
            kinematics::frame_jacobian(model, &data, fid, jac.view_mut((0, 0), (6, nv)));
            let j_ref = c.ours_cols(&matf(&f["jacobian"]));
            for r in 0..6 {
                let row: Vec<f64> = (0..nv).map(|j| jac[(r, j)]).collect();
                check(&tag, &format!("{name} jacobian row {r}"), &row, &j_ref[r]);
            }
            let d = kinematics::frame_drift(model, &data, fid);
            let drift: Vec<f64> = d.lin.iter().chain(d.ang.iter()).copied().collect();
            check(&tag, &format!("{name} drift"), &drift, &vecf(&f["drift"]));
        }
        // The standalone COM algorithms agree too.
        com::com_jacobian(model, &mut data, &q);
        check(
            &tag,
            "com (jacobian pass)",
            data.com.as_slice(),
            &vecf(&sample["com"]),
        );
        let p = *com::center_of_mass(model, &mut data, &q);
        check(
            &tag,
            "com (position only)",
            p.as_slice(),
            &vecf(&sample["com"]),
        );
    }
}

#[test]
fn humanoid24_fixed_base_matches_pinocchio() {
    run("humanoid24_fixed");
}

#[test]
fn humanoid24_floating_base_matches_pinocchio() {
    run("humanoid24_floating");
}

#[test]
fn arm7_matches_pinocchio() {
    run("arm7_fixed");
}

#[test]
fn unitree_g1_matches_pinocchio() {
    run("g1_29dof");
}

#[test]
fn talos_matches_pinocchio() {
    run("talos_full_v2");
}
