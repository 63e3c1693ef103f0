//! The layout is what the README says, and the checks catch what they claim to.

use iceoryx2::prelude::ZeroCopySend;
use shm_types::layout::{messages, Message};
use shm_types::*;

/// Size of a type as spelled in the tables.
fn spelled_size(ty: &str) -> usize {
    if let Some(inner) = ty.strip_prefix('[').and_then(|t| t.strip_suffix(']')) {
        let (elem, n) = inner.rsplit_once("; ").expect("array type spelled [T; N]");
        return spelled_size(elem) * n.parse::<usize>().expect("array length");
    }
    match ty {
        "u8" => 1,
        "u32" => 4,
        "u64" | "f64" => 8,
        "FootContact" => core::mem::size_of::<FootContact>(),
        other => panic!("unknown type {other}"),
    }
}

#[test]
fn fields_tile_each_message_without_hidden_padding() {
    for m in messages() {
        let mut offset = 0;
        for f in m.fields {
            assert_eq!(f.offset, offset, "{}.{} offset", m.rust_name, f.name);
            let ty = f.ty.trim_matches('`');
            assert_eq!(
                spelled_size(ty),
                f.size,
                "{}.{} spelled {}",
                m.rust_name,
                f.name,
                ty
            );
            offset += f.size;
        }
        assert_eq!(offset, m.size, "{} has trailing padding", m.rust_name);
        assert_eq!(m.size % m.align, 0);
    }
}

#[test]
fn type_names_are_stable() {
    let names = unsafe {
        [
            State::type_name(),
            FootContact::type_name(),
            Command::type_name(),
            Handshake::type_name(),
            Diagnostics::type_name(),
            BehaviorCommand::type_name(),
            BehaviorReply::type_name(),
        ]
    };
    let tables: Vec<&str> = messages().iter().map(|m: &Message| m.type_name).collect();
    assert_eq!(names.to_vec(), tables);
}

#[test]
fn readme_tables_match_the_code() {
    let readme = include_str!("../README.md");
    let all: Vec<String> = messages().iter().map(Message::markdown).collect();
    let stale: Vec<&str> = messages()
        .iter()
        .zip(&all)
        .filter(|(_, t)| !readme.contains(t.as_str()))
        .map(|(m, _)| m.rust_name)
        .collect();
    assert!(
        stale.is_empty(),
        "README.md is out of date for {stale:?}; its tables must read:\n\n{}",
        all.join("\n")
    );
}

fn good_state(dof: u32) -> State {
    let mut s = State::ZERO;
    s.dof = dof;
    s
}

#[test]
fn state_validation_names_the_bad_field() {
    assert_eq!(good_state(3).validate(3), Ok(()));
    assert_eq!(
        good_state(3).validate(4),
        Err(InvalidMessage::DofMismatch {
            got: 3,
            expected: 4
        })
    );
    let mut s = good_state(3);
    s.v[2] = f64::NAN;
    assert_eq!(
        s.validate(3),
        Err(InvalidMessage::NotFinite {
            field: "v",
            index: 2
        })
    );
    // Entries past dof are not looked at.
    let mut s = good_state(3);
    s.q[3] = f64::NAN;
    assert_eq!(s.validate(3), Ok(()));
    let mut s = good_state(3);
    s.base_pose[6] = 0.9;
    assert!(matches!(
        s.validate(3),
        Err(InvalidMessage::BadQuaternion { .. })
    ));
    let mut s = good_state(MAX_DOF as u32 + 1);
    s.dof = MAX_DOF as u32 + 1;
    assert!(s.validate(MAX_DOF as u32 + 1).is_err());
}

#[test]
fn command_validation() {
    let mut c = Command::ZERO;
    c.dof = 2;
    assert_eq!(c.validate(2), Ok(()));
    c.tau[1] = f64::INFINITY;
    assert_eq!(
        c.validate(2),
        Err(InvalidMessage::NotFinite {
            field: "tau",
            index: 1
        })
    );
    c.mode = mode::SAFE;
    assert_eq!(
        c.validate(2),
        Ok(()),
        "a safe command's torques are ignored"
    );
    c.mode = 7;
    assert_eq!(c.validate(2), Err(InvalidMessage::UnknownMode(7)));
}

fn handshake(role: u32, joints: &[&str], period_ns: u64) -> Handshake {
    Handshake::new(
        role,
        "robot",
        joints,
        handshake_flags::FLOATING_BASE,
        period_ns,
        42,
    )
    .unwrap()
}

#[test]
fn handshake_accepts_its_complement() {
    let d = handshake(role::DRIVER, &["a", "b"], 1_000_000);
    let c = handshake(role::CONTROLLER, &["a", "b"], 0);
    assert_eq!(c.check_peer(&d), Ok(()));
    assert_eq!(d.check_peer(&c), Ok(()));
    assert_eq!(decode_name(&d.joint_names[1]), Ok("b"));
    assert_eq!(d.dof, 2);
}

#[test]
fn handshake_mismatch_says_what_differs() {
    let c = handshake(role::CONTROLLER, &["a", "b", "c"], 1_000_000);
    let err = c
        .check_peer(&handshake(role::DRIVER, &["a", "x"], 2_000_000))
        .unwrap_err()
        .to_string();
    assert!(err.contains("dof: peer 2, ours 3"), "{err}");
    assert!(err.contains("joint 1: peer 'x', ours 'b'"), "{err}");
    assert!(err.contains("joint 2: peer (none), ours 'c'"), "{err}");
    assert!(
        err.contains("period: peer 2000000 ns, ours 1000000 ns"),
        "{err}"
    );

    let err = c
        .check_peer(&handshake(role::CONTROLLER, &["a", "b", "c"], 0))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("role: peer is controller, we are controller"),
        "{err}"
    );

    let mut old = handshake(role::DRIVER, &["a", "b", "c"], 0);
    old.protocol_version = PROTOCOL_VERSION + 1;
    let err = c.check_peer(&old).unwrap_err().to_string();
    assert!(err.contains("protocol version"), "{err}");
}

#[test]
fn names_that_do_not_fit_are_refused() {
    let long = "j".repeat(JOINT_NAME_LEN + 1);
    assert!(matches!(
        Handshake::new(role::DRIVER, "r", &[long.as_str()], 0, 0, 0),
        Err(NameError::TooLong { .. })
    ));
    assert!(matches!(
        encode_name::<8>("a\0b"),
        Err(NameError::ContainsNul(_))
    ));
    let many: Vec<String> = (0..=MAX_DOF).map(|i| format!("j{i}")).collect();
    assert_eq!(
        Handshake::new(role::DRIVER, "r", &many, 0, 0, 0),
        Err(NameError::TooManyJoints(MAX_DOF + 1))
    );
    assert_eq!(decode_name(&[0xff, 0]), Err(NameError::NotUtf8));
}

#[test]
fn joint_hash_depends_on_order() {
    let ab = handshake(role::DRIVER, &["a", "b"], 0);
    let ba = handshake(role::DRIVER, &["b", "a"], 0);
    assert_ne!(ab.joint_names_hash, ba.joint_names_hash);
}
