//! Property tests of the receivers' checks (issue 20): seeded random and mutated messages,
//! each checked against what the contract says, never a panic. The generator is a
//! SplitMix64 so every failure replays from its seed and case number.

use core::mem::{offset_of, size_of};
use shm_types::*;

/// SplitMix64.
struct Mix(u64);
impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    /// A value a broken peer might send: special, absurd, edge or ordinary.
    fn value(&mut self) -> f64 {
        const POOL: [f64; 14] = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e6,
            1e3,
        ];
        match self.below(3) {
            0 => POOL[self.below(POOL.len())],
            1 => f64::from_bits(self.next()),
            _ => (self.next() as f64 / u64::MAX as f64 - 0.5) * 4.0,
        }
    }
}

/// The bytes of a plain message (every field a number or byte array, no padding: see
/// contract.rs), to write random or flipped bytes into.
fn bytes_of<T: Copy>(m: &mut T) -> &mut [u8] {
    // SAFETY: T is one of the repr(C) messages, all of whose bit patterns are valid.
    unsafe { core::slice::from_raw_parts_mut(m as *mut T as *mut u8, size_of::<T>()) }
}

const DOF: u32 = 5;
const LOWER: [f64; 5] = [-1.0, -2.0, 0.0, -f64::INFINITY, -0.5];
const UPPER: [f64; 5] = [1.0, 0.5, 2.5, f64::INFINITY, 0.5];
const NOW: u64 = 50_000_000_000;

fn good_state() -> State {
    let mut s = State::ZERO;
    s.dof = DOF;
    s.stamp_ns = NOW - 500_000;
    s.base_pose[2] = 0.9;
    s
}

/// What `validate` must say, written from the contract's words: the dof of the
/// handshake, finite q, v (first `dof`), base pose and twist, and a unit quaternion.
fn expected_valid(s: &State) -> bool {
    if s.dof != DOF {
        return false;
    }
    let n = DOF as usize;
    let finite = s.q[..n]
        .iter()
        .chain(&s.v[..n])
        .chain(&s.base_pose)
        .chain(&s.base_twist)
        .all(|x| x.is_finite());
    let norm = s.base_pose[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
    finite && (norm - 1.0).abs() <= 1e-6
}

/// What `check_plausible` must say (after a valid `validate`), from the README's bounds.
fn expected_plausible(s: &State, floating: bool) -> bool {
    if s.stamp_ns > NOW + Plausibility::FUTURE_TOLERANCE_NS {
        return false;
    }
    let n = DOF as usize;
    let joints = (0..n).all(|j| {
        let m = Plausibility::joint_margin(LOWER[j], UPPER[j]);
        let lo = (LOWER[j] - m).max(-Plausibility::MAX_JOINT_POSITION);
        let hi = (UPPER[j] + m).min(Plausibility::MAX_JOINT_POSITION);
        s.q[j] >= lo && s.q[j] <= hi && s.v[j].abs() <= Plausibility::MAX_JOINT_SPEED
    });
    let base = !floating
        || (s.base_pose[..3]
            .iter()
            .all(|x| x.abs() <= Plausibility::MAX_BASE_POSITION)
            && s.base_twist[..3]
                .iter()
                .all(|x| x.abs() <= Plausibility::MAX_BASE_LINEAR_SPEED)
            && s.base_twist[3..]
                .iter()
                .all(|x| x.abs() <= Plausibility::MAX_BASE_ANGULAR_SPEED));
    joints && base
}

/// The value an error names must be the bad one.
fn named_value(s: &State, field: &str, index: usize) -> f64 {
    match field {
        "q" => s.q[index],
        "v" => s.v[index],
        "base_pose" => s.base_pose[index],
        "base_twist" => s.base_twist[index],
        other => panic!("unknown field {other}"),
    }
}

fn check_state(s: &State, case: &str) {
    let valid = s.validate(DOF);
    assert_eq!(valid.is_ok(), expected_valid(s), "{case}: {valid:?}");
    match valid {
        Err(InvalidMessage::NotFinite { field, index }) => {
            assert!(!named_value(s, field, index).is_finite(), "{case}");
        }
        Err(InvalidMessage::DofMismatch { got, expected }) => {
            assert!(got == s.dof && expected == DOF && got != DOF, "{case}")
        }
        Err(InvalidMessage::BadQuaternion { norm }) => {
            assert!((norm - 1.0).abs() > 1e-6, "{case}")
        }
        Err(e) => panic!("{case}: validate gave {e:?}"),
        Ok(()) => {
            let bounds = Plausibility::with_joint_limits(&LOWER, &UPPER);
            for floating in [true, false] {
                let p = s.check_plausible(&bounds, NOW, floating);
                assert_eq!(
                    p.is_ok(),
                    expected_plausible(s, floating),
                    "{case} floating {floating}: {p:?}"
                );
                match p {
                    Err(InvalidMessage::Implausible {
                        field,
                        index,
                        value,
                        lower,
                        upper,
                    }) => {
                        assert_eq!(value.to_bits(), named_value(s, field, index).to_bits());
                        assert!(!(lower..=upper).contains(&value), "{case}");
                        assert!(!p.unwrap_err().to_string().is_empty());
                    }
                    Err(InvalidMessage::FromTheFuture { ahead_ns }) => {
                        assert_eq!(s.stamp_ns - NOW, ahead_ns, "{case}")
                    }
                    Err(e) => panic!("{case}: check_plausible gave {e:?}"),
                    Ok(()) => {}
                }
            }
        }
    }
}

/// Good states with a few fields replaced by what a broken driver might send.
#[test]
fn mutated_states_are_judged_as_the_contract_says() {
    let mut r = Mix(20);
    let (mut valid, mut plausible) = (0, 0);
    for case in 0..20_000 {
        let mut s = good_state();
        for _ in 0..1 + r.below(3) {
            let n = DOF as usize;
            match r.below(8) {
                0 => s.q[r.below(n)] = r.value(),
                1 => s.v[r.below(n)] = r.value(),
                2 => s.base_pose[r.below(7)] = r.value(),
                3 => s.base_twist[r.below(6)] = r.value(),
                4 => s.stamp_ns = NOW.wrapping_add(r.next() >> r.below(64)),
                5 => s.dof = [0, DOF - 1, DOF + 1, MAX_DOF as u32 + 1, u32::MAX][r.below(5)],
                6 => s.q[n + r.below(MAX_DOF - n)] = f64::NAN,
                _ => s.q[r.below(n)] = LOWER[0] - 0.1 - r.below(3) as f64 * 0.01,
            }
        }
        check_state(&s, &format!("case {case}"));
        valid += s.validate(DOF).is_ok() as u32;
        let bounds = Plausibility::with_joint_limits(&LOWER, &UPPER);
        plausible +=
            (s.validate(DOF).is_ok() && s.check_plausible(&bounds, NOW, true).is_ok()) as u32;
    }
    assert!(
        valid > 1000 && plausible > 100,
        "the cases test nothing: {valid} valid, {plausible} plausible"
    );
}

/// States of random bytes: judged the same way (almost all are refused).
#[test]
fn random_byte_states_never_panic_and_are_judged_as_the_contract_says() {
    let mut r = Mix(21);
    for case in 0..5_000 {
        let mut s = State::ZERO;
        for b in bytes_of(&mut s).iter_mut() {
            *b = r.next() as u8;
        }
        if r.below(2) == 0 {
            s.dof = DOF;
        }
        check_state(&s, &format!("case {case}"));
    }
}

/// Commands: valid exactly when the dof matches and the mode is NORMAL with finite
/// torques or SAFE (whose torques are ignored).
#[test]
fn random_commands_are_judged_as_the_contract_says() {
    let mut r = Mix(22);
    for case in 0..20_000 {
        let mut c = Command::ZERO;
        if r.below(4) == 0 {
            for b in bytes_of(&mut c).iter_mut() {
                *b = r.next() as u8;
            }
        }
        c.dof = if r.below(5) == 0 {
            r.next() as u32
        } else {
            DOF
        };
        c.mode = [mode::NORMAL, mode::SAFE, r.next() as u32][r.below(3)];
        for _ in 0..r.below(3) {
            c.tau[r.below(DOF as usize)] = r.value();
        }
        let n = DOF as usize;
        let expected = c.dof == DOF
            && match c.mode {
                mode::NORMAL => c.tau[..n].iter().all(|t| t.is_finite()),
                mode::SAFE => true,
                _ => false,
            };
        let got = c.validate(DOF);
        assert_eq!(got.is_ok(), expected, "case {case}: {got:?}");
        match got {
            Err(InvalidMessage::NotFinite { field, index }) => {
                assert!(field == "tau" && !c.tau[index].is_finite(), "case {case}")
            }
            Err(InvalidMessage::UnknownMode(m)) => {
                assert!(m == c.mode && m != mode::NORMAL && m != mode::SAFE)
            }
            Err(InvalidMessage::DofMismatch { got, .. }) => assert_ne!(got, DOF),
            Err(e) => panic!("case {case}: {e:?}"),
            Ok(()) => {}
        }
    }
}

fn driver(joints: &[&str]) -> Handshake {
    Handshake::new(
        role::DRIVER,
        "robot",
        joints,
        handshake_flags::FLOATING_BASE,
        1_000_000,
        7,
    )
    .unwrap()
}

/// Every byte of a driver's handshake flipped (each bit pattern of a few masks): the
/// controller accepts exactly the flips the contract allows (the session; the LOCKSTEP
/// bit; a period still in range; a robot name still NUL-padded UTF-8; joint-name slots
/// past dof), and refuses every other one with a reason.
#[test]
fn every_flipped_handshake_byte_is_judged_as_the_contract_says() {
    let joints = ["hip", "knee", "ankle"];
    let ours = Handshake::new(
        role::CONTROLLER,
        "robot",
        &joints,
        handshake_flags::FLOATING_BASE,
        0,
        9,
    )
    .unwrap();
    let good = driver(&joints);
    assert_eq!(ours.check_peer(&good), Ok(()));
    let field = |off: usize, start: usize, len: usize| (start..start + len).contains(&off);
    let names = offset_of!(Handshake, joint_names);
    let mut r = Mix(23);
    let (mut accepted, mut refused) = (0, 0);
    for off in 0..size_of::<Handshake>() {
        for mask in [0x01u8, 0x80, 0xff, r.next() as u8 | 1] {
            let mut h = good;
            bytes_of(&mut h)[off] ^= mask;
            let expected = if field(off, offset_of!(Handshake, session), 8) {
                true
            } else if field(off, offset_of!(Handshake, flags), 4) {
                h.flags == good.flags | handshake_flags::LOCKSTEP
            } else if field(off, offset_of!(Handshake, period_ns), 8) {
                (PERIOD_NS_MIN..=PERIOD_NS_MAX).contains(&h.period_ns)
            } else if field(off, offset_of!(Handshake, robot_name), ROBOT_NAME_LEN) {
                let end = h
                    .robot_name
                    .iter()
                    .position(|&b| b == 0)
                    .unwrap_or(ROBOT_NAME_LEN);
                decode_name(&h.robot_name).is_ok() && h.robot_name[end..].iter().all(|&b| b == 0)
            } else if off >= names {
                (off - names) / JOINT_NAME_LEN >= joints.len()
            } else {
                false
            };
            let got = ours.check_peer(&h);
            assert_eq!(got.is_ok(), expected, "byte {off} ^ {mask:#04x}: {got:?}");
            match got {
                Ok(()) => accepted += 1,
                Err(e) => {
                    refused += 1;
                    assert!(
                        !e.differences.is_empty() && e.differences.iter().all(|d| d.contains(": "))
                    );
                }
            }
        }
    }
    assert!(accepted > 0 && refused > 0);
}

/// Handshakes of random bytes: never a panic, never accepted (the chance that random
/// bytes spell our version, role, dof, hash and names is nil), every refusal says why.
#[test]
fn random_byte_handshakes_are_refused_with_reasons() {
    let ours = driver(&["a", "b"]);
    let mut r = Mix(24);
    for case in 0..2_000 {
        let mut h = Handshake::ZERO;
        for b in bytes_of(&mut h).iter_mut() {
            *b = r.next() as u8;
        }
        if r.below(2) == 0 {
            h.protocol_version = PROTOCOL_VERSION;
            h.role = role::CONTROLLER;
            h.dof = 2;
        }
        let e = ours.check_peer(&h).expect_err(&format!("case {case}"));
        assert!(!e.to_string().is_empty());
    }
}
