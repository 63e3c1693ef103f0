//! Live changes of the running behavior and torque limits, in the model's own constrained
//! dynamics: every kind of change keeps the torque continuous (and without the blend the
//! same change jumps), refused changes leave the loop untouched, and saturation keeps the
//! higher levels exact by scaling the lower ones.

// Per-joint checks index several parallel arrays with one index.
#![allow(clippy::needless_range_loop)]
use controller::control::behavior::PaperOrder;
use controller::control::law::Law;
use controller::control::spec::paper_sec5;
use controller::control::{
    Behavior, Change, ChangeError, Gains, Hierarchy, Primitive, PrimitiveKind, WholeBody,
};
use controller::model::{builtin, configuration, contact, dynamics, BaseKind, Data, Model};
use nalgebra::DVector;

const DT: f64 = 1e-3;

/// The humanoid on both (bilateral) feet, integrated semi-implicitly at DT.
struct Sim {
    model: Model,
    data: Data,
    cd: contact::ContactData,
    feet: Vec<usize>,
    q: DVector<f64>,
    v: DVector<f64>,
    tau: Vec<f64>,
    full: Vec<f64>,
}

impl Sim {
    fn humanoid() -> Self {
        let model = builtin::humanoid(BaseKind::Floating);
        let mut q = configuration::neutral(&model);
        for (name, x) in [
            ("knee", 0.4),
            ("hip_pitch", 0.2),
            ("ankle_pitch", -0.2),
            ("elbow", 0.5),
        ] {
            for side in ["l_", "r_"] {
                let j = model.joint_index(&format!("{side}{name}")).unwrap();
                q[7 + j] = x;
            }
        }
        let feet = vec![
            model.frame_id("l_sole").unwrap(),
            model.frame_id("r_sole").unwrap(),
        ];
        Sim {
            data: Data::new(&model),
            cd: contact::ContactData::new(&model, 2),
            tau: vec![0.0; model.joint_names.len()],
            full: vec![0.0; model.nv],
            v: DVector::zeros(model.nv),
            q: DVector::from_vec(q),
            feet,
            model,
        }
    }

    /// One cycle: the law's torque, then the plant's step. Returns the torque.
    fn step(&mut self, law: &mut WholeBody, ctl: &mut Data) -> Vec<f64> {
        law.update(&self.model, ctl, &self.q, &self.v, &mut self.tau)
            .unwrap();
        let nb = self.model.base_nv();
        self.full[nb..].copy_from_slice(&self.tau);
        contact::constrained_forward_dynamics(
            &self.model,
            &mut self.data,
            &mut self.cd,
            self.q.as_slice(),
            self.v.as_slice(),
            &self.full,
            &self.feet,
            None,
        )
        .unwrap();
        self.v.axpy(DT, &self.data.ddq, 1.0);
        let q0 = self.q.clone();
        configuration::integrate(
            &self.model,
            q0.as_slice(),
            self.v.as_slice(),
            DT,
            self.q.as_mut_slice(),
        );
        self.tau.clone()
    }
}

fn max_step(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Run 300 cycles, apply `change` at cycle 150; the largest per-cycle torque step in the
/// 150 cycles before the change and in the 150 from it.
fn steps_around(blend: f64, change: impl Fn(&Model) -> Change) -> (f64, f64) {
    let mut sim = Sim::humanoid();
    let mut b = paper_sec5(&sim.model, PaperOrder::CogFirst).unwrap();
    b.blend = blend;
    let mut law = WholeBody::new(&sim.model, b, DT);
    let mut ctl = Data::new(&sim.model);
    let mut last = sim.step(&mut law, &mut ctl);
    let (mut before, mut after) = (0.0f64, 0.0f64);
    for k in 1..300 {
        if k == 150 {
            let mut c = change(&sim.model);
            law.apply(&sim.model, &mut c).unwrap();
            // A loaded behavior brings its own window; use the one under test.
            law.behavior.blend = blend;
        }
        let tau = sim.step(&mut law, &mut ctl);
        assert!(tau.iter().all(|x| x.is_finite()));
        let s = max_step(&tau, &last);
        if k < 150 {
            // Skip the start-up transient.
            if k > 50 {
                before = before.max(s);
            }
        } else {
            after = after.max(s);
        }
        last = tau;
    }
    (before, after)
}

#[test]
fn every_change_keeps_the_torque_continuous() {
    type Make = fn(&Model) -> Change;
    // Whether the change, applied at once, makes the torque jump. Moving the hand up to share
    // the COG's level does not: both are feasible here, so either order reaches both ẍ_ref.
    let changes: [(&str, bool, Make); 6] = [
        ("goal", true, |_| Change::Goal {
            primitive: "hand".into(),
            goal: vec![0.2, -0.3, 1.2],
        }),
        ("gains", true, |_| Change::Gains {
            primitive: "posture".into(),
            kp: Some(200.0),
            kv: Some(30.0),
            v_max: None,
        }),
        ("disable", true, |_| Change::Enable {
            primitive: "hand".into(),
            enabled: false,
        }),
        ("move up", false, |_| Change::Move {
            primitive: "hand".into(),
            level: 1,
            insert: false,
        }),
        ("move to new top level", true, |_| Change::Move {
            primitive: "posture".into(),
            level: 1,
            insert: true,
        }),
        ("load Eq. 29, other hand goal", true, |m| {
            let mut b = paper_sec5(m, PaperOrder::Shared).unwrap();
            let hand = b.hierarchy.primitive_mut("hand").unwrap();
            hand.goal.copy_from_slice(&[0.2, -0.3, 1.2]);
            Change::Load(Box::new(b))
        }),
    ];
    for (name, jumps, make) in changes {
        let (before, blended) = steps_around(0.05, make);
        let (_, abrupt) = steps_around(0.0, make);
        println!(
            "{name:>22}: largest per-cycle torque step {blended:8.3} N·m blended over 50 ms, \
             {abrupt:8.3} N·m switched at once, {before:6.3} N·m before the change"
        );
        // Without the blend the switch jumps. With it the jump J is spread by a smoothstep
        // over N = 50 cycles, whose steepest step is 1.5 J / N, on top of the steps the
        // running behavior makes by itself.
        assert_eq!(
            abrupt > 5.0 * before.max(0.05),
            jumps,
            "{name}: {abrupt} vs {before}"
        );
        let bound = 1.5 * abrupt / 50.0 + 3.0 * before.max(0.05);
        assert!(blended < bound, "{name}: {blended} N·m > {bound} N·m");
    }
}

/// Eq. 31's law at DT and its workspace.
fn cog_first(model: &Model) -> (WholeBody, Data) {
    let b = paper_sec5(model, PaperOrder::CogFirst).unwrap();
    (WholeBody::new(model, b, DT), Data::new(model))
}

/// The hand's goal moved live to (0.2, −0.3, 1.2).
fn move_the_hand(law: &mut WholeBody, model: &Model) {
    let mut c = Change::Goal {
        primitive: "hand".into(),
        goal: vec![0.2, -0.3, 1.2],
    };
    law.apply(model, &mut c).unwrap();
}

/// Largest |J q̈ + J̇ q̇ − ẍ_ref| over the rows of the level holding primitive `name`, with
/// q̈ the plant's last step.
fn level_residual(sim: &Sim, law: &WholeBody, name: &str) -> f64 {
    let h = law.hierarchy();
    let p = h.find(name).unwrap();
    let l = h.levels.iter().position(|m| m.contains(&p)).unwrap();
    let task = &h.tasks[l];
    (0..task.rows)
        .map(|r| {
            let a = (0..sim.model.nv)
                .map(|c| task.jacobian[(r, c)] * sim.data.ddq[c])
                .sum::<f64>();
            (a + task.drift[r] - task.xddot_ref[r]).abs()
        })
        .fold(0.0, f64::max)
}

/// A new hand goal reaches the hand as a jump in its reference that fades out, not as a
/// torque offset: through the whole blend the COG above it (Eq. 31) stays exact in the
/// plant's own dynamics, while the hand's reference moves on from where it was.
#[test]
fn a_goal_change_keeps_the_levels_above_it_exact() {
    let mut sim = Sim::humanoid();
    let (mut law, mut ctl) = cog_first(&sim.model);
    let hand = law.hierarchy().find("hand").unwrap();
    let hand_ref = |law: &WholeBody| {
        let h = law.hierarchy();
        let l = h.levels.iter().position(|m| m.contains(&hand)).unwrap();
        DVector::from_column_slice(&h.tasks[l].xddot_ref.as_slice()[..3])
    };
    let (mut worst, mut moved) = (0.0f64, 0.0f64);
    let mut last = None;
    for k in 0..220 {
        if k == 150 {
            move_the_hand(&mut law, &sim.model);
        }
        sim.step(&mut law, &mut ctl);
        if k >= 100 {
            worst = worst.max(level_residual(&sim, &law, "cog"));
            let r = hand_ref(&law);
            if k == 150 {
                let before: &DVector<f64> = last.as_ref().unwrap();
                assert!((&r - before).norm() < 0.05, "the hand's reference jumped");
            }
            if k >= 150 {
                moved = moved.max((&r - last.as_ref().unwrap()).norm());
            }
            last = Some(r);
        }
        assert!(law.blending() == (150..199).contains(&k), "cycle {k}");
    }
    println!("COG level residual through the change: {worst:e} m/s²");
    assert!(worst < 1e-9, "the COG level off its reference by {worst}");
    assert!(moved > 0.01, "the hand's reference did not move ({moved})");
}

/// A disabled task is not evaluated: a goal change then, or a disable during a carried
/// change, leaves nothing pending (the blend ends with its window).
#[test]
fn a_disabled_task_carries_nothing() {
    let mut sim = Sim::humanoid();
    let (mut law, mut ctl) = cog_first(&sim.model);
    let enable = |law: &mut WholeBody, model: &Model, enabled: bool| {
        let mut c = Change::Enable {
            primitive: "hand".into(),
            enabled,
        };
        law.apply(model, &mut c).unwrap();
    };
    for k in 0..300 {
        match k {
            20 => move_the_hand(&mut law, &sim.model),
            30 => enable(&mut law, &sim.model, false),
            150 => move_the_hand(&mut law, &sim.model),
            _ => {}
        }
        sim.step(&mut law, &mut ctl);
        // The disable at 30 blends the torque for 50 cycles; nothing is pending after.
        if k >= 80 {
            assert!(!law.blending(), "cycle {k}: still blending");
        }
    }
    let hand = law.hierarchy().find("hand").unwrap();
    assert!(!law.hierarchy().primitives[hand].carrying());
}

#[test]
fn refused_changes_leave_the_loop_untouched() {
    let run = |bad: bool| -> Vec<Vec<f64>> {
        let mut sim = Sim::humanoid();
        let mut law = WholeBody::new(
            &sim.model,
            paper_sec5(&sim.model, PaperOrder::CogFirst).unwrap(),
            DT,
        );
        let mut ctl = Data::new(&sim.model);
        let arm = builtin::arm7();
        let mut out = Vec::new();
        for k in 0..60 {
            if bad && k == 30 {
                let m = &sim.model;
                let mut e = |mut c: Change| match law.apply(m, &mut c) {
                    Ok(_) => panic!("a bad change was applied"),
                    Err(e) => e,
                };
                assert!(matches!(
                    e(Change::Goal {
                        primitive: "hnad".into(),
                        goal: vec![0.0; 3]
                    }),
                    ChangeError::UnknownPrimitive { .. }
                ));
                let err = e(Change::Goal {
                    primitive: "hand".into(),
                    goal: vec![0.0; 2],
                });
                assert_eq!(
                    err.to_string(),
                    "primitive 'hand' takes a goal of 3 numbers, got 2"
                );
                assert!(matches!(
                    e(Change::Goal {
                        primitive: "hand".into(),
                        goal: vec![0.0, f64::NAN, 0.0]
                    }),
                    ChangeError::BadValue { .. }
                ));
                assert!(matches!(
                    e(Change::Gains {
                        primitive: "cog".into(),
                        kp: Some(10.0),
                        kv: Some(-1.0),
                        v_max: None
                    }),
                    ChangeError::BadValue { .. }
                ));
                assert!(matches!(
                    e(Change::Move {
                        primitive: "cog".into(),
                        level: 4,
                        insert: false
                    }),
                    ChangeError::NoLevel { .. }
                ));
                let arm_behavior = Behavior::from_toml_str(
                    &arm,
                    "name = \"a\"\n[[level]]\n[[level.primitive]]\nname = \"p\"\nkind = \"posture\"\nkp = 1.0\nkv = 1.0\n",
                    "t",
                )
                .unwrap();
                assert!(matches!(
                    e(Change::Load(Box::new(arm_behavior))),
                    ChangeError::OtherModel(_)
                ));
                assert_eq!(law.changes, 0);
            }
            out.push(sim.step(&mut law, &mut ctl));
        }
        out
    };
    assert_eq!(
        run(true),
        run(false),
        "a refused change altered the torques"
    );
}

/// A 7-dof arm: the tool position on top, a posture below; efforts cut until the posture
/// cannot have all it asks for.
#[test]
fn torque_limits_scale_the_lowest_level_first() {
    let mut model = builtin::arm7();
    let tool = model.frame_id("tool").unwrap();
    let ready = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    let q = ready.to_vec();
    let v = vec![0.3, -0.2, 0.1, 0.4, -0.3, 0.2, 0.1];
    let mut data = Data::new(&model);
    dynamics::compute_all_terms(&model, &mut data, &q, &v);
    let hand = Primitive::new(
        &model,
        "tool",
        PrimitiveKind::FramePosition { frame: tool },
        Gains {
            kp: 100.0,
            kv: 20.0,
            v_max: 0.3,
        },
        vec![0.4, 0.1, 0.5],
    );
    let posture = Primitive::new(
        &model,
        "posture",
        PrimitiveKind::Posture,
        Gains {
            kp: 900.0,
            kv: 60.0,
            v_max: 10.0,
        },
        vec![1.0, 0.5, -1.0, -1.0, 1.0, 2.5, -1.0],
    );
    let mut h = Hierarchy::new(&model, vec![hand, posture], vec![vec![0], vec![1]], None);
    let free = h.update(&model, &data, &q, &v).clone();
    let need_top: Vec<f64> = (0..7)
        .map(|j| (h.parts[(j, 0)] + h.parts[(j, 1)]).abs())
        .collect();
    // Efforts between what the top level needs and what the whole behavior wants.
    for j in 0..7 {
        let e = need_top[j] + 0.3 * (free[j].abs() - need_top[j]).max(0.0) + 1e-3;
        model.limits[j].effort = e;
    }
    h.limit_to_efforts(&model);
    let tau = h.update(&model, &data, &q, &v).clone();
    let s = &h.saturation;
    assert!(s.joints_over > 0 && !s.clipped, "{s:?}");
    assert!(
        s.scale[2] < 1.0 && s.scale[1] == 1.0 && s.scale[0] == 1.0,
        "{s:?}"
    );
    for j in 0..7 {
        assert!(tau[j].abs() <= model.limits[j].effort + 1e-12, "joint {j}");
        assert_eq!(s.joint[j], free[j].abs() > model.limits[j].effort);
    }
    // The top level is still exact under the limited torque (decoupling to 1e-8).
    let mut d2 = Data::new(&model);
    dynamics::forward_dynamics(&model, &mut d2, &q, &v, tau.as_slice());
    let t = &h.tasks[0];
    for r in 0..3 {
        let acc: f64 = (0..7).map(|c| t.jacobian[(r, c)] * d2.ddq[c]).sum::<f64>() + t.drift[r];
        assert!(
            (acc - t.xddot_ref[r]).abs() < 1e-8 * t.xddot_ref[r].abs().max(1.0),
            "row {r}"
        );
    }
    // Efforts below what the top level needs: the sum is clipped, and that is reported.
    for j in 0..7 {
        model.limits[j].effort = 0.5 * need_top[j].max(1e-3);
    }
    h.limit_to_efforts(&model);
    let tau = h.update(&model, &data, &q, &v).clone();
    assert!(h.saturation.clipped);
    for j in 0..7 {
        assert!(tau[j].abs() <= model.limits[j].effort + 1e-12);
    }
}

/// The per-cycle diagnostics carry each primitive's error and each level's feasibility.
#[test]
fn diagnostics_report_errors_and_feasibility() {
    let mut sim = Sim::humanoid();
    let mut law = WholeBody::new(
        &sim.model,
        paper_sec5(&sim.model, PaperOrder::CogFirst).unwrap(),
        DT,
    );
    let mut ctl = Data::new(&sim.model);
    sim.step(&mut law, &mut ctl);
    let mut d = shm_types::Diagnostics::ZERO;
    law.diagnostics(&mut d);
    let h = law.hierarchy();
    assert_eq!((d.n_tasks, d.n_levels), (4, 4));
    let hand = h.find("hand").unwrap();
    let frame = sim.model.frame_id("r_palm").unwrap();
    let x = controller::model::kinematics::frame_placement(&sim.model, &ctl, frame).trans;
    let goal = nalgebra::Vector3::from_column_slice(&h.primitives[hand].goal);
    assert!((d.task_error[hand] - (goal - x).norm()).abs() < 1e-12);
    let cog = h.find("cog").unwrap();
    let c = &h.primitives[cog].goal;
    let e = ((c[0] - ctl.com[0]).powi(2) + (c[1] - ctl.com[1]).powi(2)).sqrt();
    assert!((d.task_error[cog] - e).abs() < 1e-12);
    for (l, r) in h.reports.iter().enumerate() {
        assert_eq!(
            (d.level_rank[l], d.level_dim[l]),
            (r.rank as u32, r.rows as u32)
        );
    }
    // The posture level has 24 rows but only what the supports and levels above leave.
    assert!(d.level_rank[3] < d.level_dim[3]);
}

/// Issue 20 item 4: a change that changes nothing (`set-gains --kp nan`, i.e. every gain
/// kept; the same gains, goal, flag or level) is accepted and leaves the torques
/// bit-identical to an undisturbed run; it is not counted as a change.
#[test]
fn noop_changes_leave_the_torques_bit_identical() {
    let run = |noop: bool| -> (Vec<Vec<f64>>, u64) {
        let mut sim = Sim::humanoid();
        let mut law = WholeBody::new(
            &sim.model,
            paper_sec5(&sim.model, PaperOrder::CogFirst).unwrap(),
            DT,
        );
        let mut ctl = Data::new(&sim.model);
        let mut out = Vec::new();
        for k in 0..80 {
            if noop && k == 30 {
                let h = &law.behavior.hierarchy;
                let find = |name: &str| h.primitives.iter().find(|p| p.name == name).unwrap();
                let hand = find("hand");
                assert!(matches!(
                    hand.goal_source,
                    controller::control::GoalSource::Given
                ));
                let hand_goal = hand.goal.clone();
                let g = find("posture").gains;
                let cog = h.primitives.iter().position(|p| p.name == "cog").unwrap();
                let cog_level = h.levels.iter().position(|l| l == &[cog]).unwrap();
                let changes = [
                    Change::Gains {
                        primitive: "hand".into(),
                        kp: None,
                        kv: None,
                        v_max: None,
                    },
                    Change::Gains {
                        primitive: "posture".into(),
                        kp: Some(g.kp),
                        kv: Some(g.kv),
                        v_max: Some(g.v_max),
                    },
                    Change::Goal {
                        primitive: "hand".into(),
                        goal: hand_goal,
                    },
                    Change::Enable {
                        primitive: "hand".into(),
                        enabled: true,
                    },
                    Change::Move {
                        primitive: "cog".into(),
                        level: cog_level,
                        insert: false,
                    },
                ];
                for mut c in changes {
                    law.apply(&sim.model, &mut c).unwrap();
                }
            }
            out.push(sim.step(&mut law, &mut ctl));
        }
        (out, law.changes)
    };
    let (calm, _) = run(false);
    let (touched, changes) = run(true);
    assert_eq!(changes, 0, "a no-op was counted as a change");
    let first = calm.iter().zip(&touched).position(|(a, b)| a != b);
    assert_eq!(
        first, None,
        "a no-op change altered the torques from cycle {first:?}"
    );
}

/// Issue 20 item 7: the blend window is counted in cycles of the period the driver
/// announces (`Law::activate`, called by the loop at the handshake), not of the one the
/// law was built with: a law built for 1 ms and told 2 ms blends exactly as one built for
/// 2 ms, and differently from one left at 1 ms.
#[test]
fn the_blend_window_follows_the_drivers_period() {
    let run = |built: f64, told: Option<f64>| -> Vec<Vec<f64>> {
        let mut sim = Sim::humanoid();
        let mut b = paper_sec5(&sim.model, PaperOrder::CogFirst).unwrap();
        b.blend = 0.05;
        let mut law = WholeBody::new(&sim.model, b, built);
        if let Some(p) = told {
            law.activate(p);
        }
        let mut ctl = Data::new(&sim.model);
        let mut out = Vec::new();
        for k in 0..120 {
            if k == 40 {
                move_the_hand(&mut law, &sim.model);
            }
            out.push(sim.step(&mut law, &mut ctl));
        }
        out
    };
    let two_ms = run(2e-3, None);
    assert!(
        two_ms == run(1e-3, Some(2e-3)),
        "activate(2 ms) differs from 2 ms"
    );
    assert!(
        two_ms != run(1e-3, None),
        "the period does not matter to the blend"
    );
    // Nonsense periods are ignored.
    let one_ms = run(1e-3, None);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(one_ms == run(1e-3, Some(bad)), "activate({bad}) was taken");
    }
}

/// A new driver session (`Law::activate`) takes the goals held where they are (`current`)
/// again from its first state; without one they stay where the first session left them.
#[test]
fn activation_takes_current_goals_again() {
    let model = builtin::arm7();
    let mut data = Data::new(&model);
    let posture_goal = |law: &WholeBody| {
        let h = &law.behavior.hierarchy;
        h.primitives
            .iter()
            .find(|p| p.name == "posture")
            .unwrap()
            .goal
            .clone()
    };
    let mut law = WholeBody::new(
        &model,
        Behavior::builtin_or_file(&model, "hold").unwrap(),
        DT,
    );
    let mut tau = vec![0.0; 7];
    let v = DVector::zeros(7);
    let mut step = |law: &mut WholeBody, q: &[f64]| {
        let q = DVector::from_column_slice(q);
        dynamics::compute_all_terms(&model, &mut data, q.as_slice(), v.as_slice());
        law.update(&model, &mut data, &q, &v, &mut tau).unwrap();
    };
    let q1 = [0.1, -0.5, 0.2, -2.0, 0.1, 1.5, 0.3];
    let q2 = [-0.2, 0.3, -0.1, -1.2, 0.4, 2.0, -0.5];
    law.activate(DT);
    step(&mut law, &q1);
    assert_eq!(posture_goal(&law), q1.to_vec());
    step(&mut law, &q2);
    assert_eq!(posture_goal(&law), q1.to_vec(), "latched once per session");
    law.activate(DT);
    step(&mut law, &q2);
    assert_eq!(
        posture_goal(&law),
        q2.to_vec(),
        "a new session holds where it starts"
    );
}
