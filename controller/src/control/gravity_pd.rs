//! The stand-in control law: gravity compensation plus a joint PD toward the neutral
//! posture, scaled by the joint-space inertia so one pair of gains suits every joint.

use super::law::{Law, LawError};
use crate::model::{dynamics, Data, Model};
use nalgebra::DVector;

/// Fraction of a joint's range kept between the target and either limit.
const TARGET_MARGIN: f64 = 0.05;

/// τ = [A(q) q̈_d + g(q)]_joints with q̈_d = kp (q_0 − q) − kd q̇ on the joints, zero on the
/// base; q_0 is the neutral posture kept 5 % of each joint's range away from its limits
/// (a target on a hard stop would press against it).
#[derive(Debug, Clone)]
pub struct GravityPd {
    /// Stiffness, 1/s².
    pub kp: f64,
    /// Damping, 1/s.
    pub kd: f64,
    target: Vec<f64>,
    accel: Vec<f64>,
}

impl GravityPd {
    pub fn new(model: &Model, kp: f64, kd: f64) -> Self {
        let target = model
            .limits
            .iter()
            .map(|l| {
                let margin = TARGET_MARGIN * (l.upper - l.lower);
                0.0f64.clamp(l.lower + margin, l.upper - margin)
            })
            .collect();
        Self {
            kp,
            kd,
            target,
            accel: vec![0.0; model.nv],
        }
    }
}

impl Law for GravityPd {
    fn update(
        &mut self,
        model: &Model,
        data: &mut Data,
        q: &DVector<f64>,
        v: &DVector<f64>,
        tau: &mut [f64],
    ) -> Result<(), LawError> {
        let (bq, bv) = (model.nq - tau.len(), model.base_nv());
        if tau.len() != self.target.len() || q.len() != model.nq || v.len() != model.nv {
            return Err(LawError::Failed(
                "state or torque length differs from the model",
            ));
        }
        for j in 0..tau.len() {
            self.accel[bv + j] = self.kp * (self.target[j] - q[bq + j]) - self.kd * v[bv + j];
        }
        let a = dynamics::crba(model, data, q.as_slice());
        for j in 0..tau.len() {
            let row = bv + j;
            tau[j] = (0..model.nv).map(|c| a[(row, c)] * self.accel[c]).sum();
        }
        let g = dynamics::gravity(model, data, q.as_slice());
        for j in 0..tau.len() {
            tau[j] += g[bv + j];
        }
        match tau.iter().position(|t| !t.is_finite()) {
            Some(j) => Err(LawError::NonFinite(j)),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::builtin;
    use crate::model::configuration::neutral;

    #[test]
    fn at_the_target_at_rest_it_is_pure_gravity_compensation() {
        let model = builtin::arm7();
        let mut data = Data::new(&model);
        let mut law = GravityPd::new(&model, 100.0, 20.0);
        let mut q = DVector::from_vec(neutral(&model));
        for (j, t) in law.target.clone().iter().enumerate() {
            q[j] = *t;
        }
        let v = DVector::zeros(model.nv);
        let mut tau = vec![0.0; 7];
        law.update(&model, &mut data, &q, &v, &mut tau).unwrap();
        let g = dynamics::gravity(&model, &mut data, q.as_slice()).to_vec();
        for j in 0..7 {
            assert!((tau[j] - g[j]).abs() < 1e-12);
        }
    }

    #[test]
    fn pulls_back_toward_the_target_and_damps() {
        let model = builtin::arm7();
        let mut data = Data::new(&model);
        let mut law = GravityPd::new(&model, 100.0, 20.0);
        let mut q = DVector::from_vec(law.target.clone());
        q[3] += 0.1;
        let mut v = DVector::zeros(7);
        v[5] = 1.0;
        let mut tau = vec![0.0; 7];
        law.update(&model, &mut data, &q, &v, &mut tau).unwrap();
        let g = dynamics::gravity(&model, &mut data, q.as_slice()).to_vec();
        let extra: Vec<f64> = (0..7).map(|j| tau[j] - g[j]).collect();
        // The PD part is A q̈_d with q̈_d = kp (q_0 − q) − kd q̇.
        let a = dynamics::crba(&model, &mut data, q.as_slice()).clone();
        let mut accel = DVector::zeros(7);
        accel[3] = -10.0;
        accel[5] = -20.0;
        let expect = &a * &accel;
        for j in 0..7 {
            assert!((extra[j] - expect[j]).abs() < 1e-9, "joint {j}");
        }
    }

    #[test]
    fn wrong_lengths_are_an_error_not_a_panic() {
        let model = builtin::arm7();
        let mut data = Data::new(&model);
        let mut law = GravityPd::new(&model, 1.0, 1.0);
        let q = DVector::zeros(7);
        let v = DVector::zeros(7);
        let mut tau = vec![0.0; 6];
        assert!(law.update(&model, &mut data, &q, &v, &mut tau).is_err());
    }
}
