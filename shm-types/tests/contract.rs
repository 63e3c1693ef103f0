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

#[test]
fn handshake_refuses_absurd_periods_flags_and_names() {
    let c = handshake(role::CONTROLLER, &["a", "b"], 0);
    for bad in [0, 1, PERIOD_NS_MIN - 1, PERIOD_NS_MAX + 1, u64::MAX] {
        let err = c
            .check_peer(&handshake(role::DRIVER, &["a", "b"], bad))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(&format!("period: peer announces {bad} ns")),
            "{err}"
        );
    }
    for good in [PERIOD_NS_MIN, 1_000_000, PERIOD_NS_MAX] {
        assert_eq!(
            c.check_peer(&handshake(role::DRIVER, &["a", "b"], good)),
            Ok(())
        );
    }
    // A controller may leave the period to the driver (0), but not announce nonsense.
    let d = handshake(role::DRIVER, &["a", "b"], 1_000_000);
    assert_eq!(d.check_peer(&c), Ok(()));
    let err = d
        .check_peer(&handshake(role::CONTROLLER, &["a", "b"], u64::MAX))
        .unwrap_err()
        .to_string();
    assert!(err.contains("period: peer announces"), "{err}");

    let mut odd = d;
    odd.robot_name[0] = 0xff;
    let err = c.check_peer(&odd).unwrap_err().to_string();
    assert!(err.contains("robot name"), "{err}");
    let mut odd = d;
    odd.robot_name[10] = b'x';
    let err = c.check_peer(&odd).unwrap_err().to_string();
    assert!(err.contains("robot name"), "garbage after the NUL: {err}");
    let mut odd = d;
    odd.flags |= 1 << 7;
    let err = c.check_peer(&odd).unwrap_err().to_string();
    assert!(err.contains("flags: peer sets unknown bits 0x80"), "{err}");
}

#[test]
fn implausible_states_are_invalid() {
    let inf = f64::INFINITY;
    let bounds = Plausibility::with_joint_limits(&[-1.0, 0.0, -inf], &[1.0, 0.5, inf]);
    let now = 20_000_000_000;
    let mut good = good_state(3);
    good.stamp_ns = now - 1_000;
    good.q[..3].copy_from_slice(&[1.15, -0.09, 123.0]);
    assert_eq!(good.validate(3), Ok(()));
    assert_eq!(good.check_plausible(&bounds, now, true), Ok(()));

    // A stamp from the future: the age would saturate to 0 and hide it.
    let mut s = good;
    s.stamp_ns = now + 10_000_000_000;
    assert_eq!(
        s.check_plausible(&bounds, now, true),
        Err(InvalidMessage::FromTheFuture {
            ahead_ns: 10_000_000_000
        })
    );
    s.stamp_ns = now + Plausibility::FUTURE_TOLERANCE_NS;
    assert_eq!(
        s.check_plausible(&bounds, now, true),
        Ok(()),
        "within tolerance"
    );

    // Joint ranges widened by 10 % or 0.1; continuous joints bounded by 1e6.
    for (j, x) in [
        (0, 1.25),
        (0, -1.25),
        (1, 0.61),
        (1, -0.11),
        (2, 1e300),
        (0, 1e300),
    ] {
        let mut s = good;
        s.q[j] = x;
        let e = s.check_plausible(&bounds, now, true).unwrap_err();
        assert!(
            matches!(e, InvalidMessage::Implausible { field: "q", index, .. } if index == j),
            "q[{j}] = {x}: {e:?}"
        );
        assert!(e.to_string().starts_with(&format!("q[{j}] = ")), "{e}");
    }
    let mut s = good;
    s.v[1] = -1e300;
    assert!(matches!(
        s.check_plausible(&bounds, now, true),
        Err(InvalidMessage::Implausible {
            field: "v",
            index: 1,
            ..
        })
    ));
    let mut s = good;
    s.base_pose[2] = 1e300;
    assert!(matches!(
        s.check_plausible(&bounds, now, true),
        Err(InvalidMessage::Implausible {
            field: "base_pose",
            index: 2,
            ..
        })
    ));
    assert_eq!(
        s.check_plausible(&bounds, now, false),
        Ok(()),
        "a fixed base's pose is not looked at"
    );
    for i in 0..6 {
        let mut s = good;
        s.base_twist[i] = 1e300;
        assert!(matches!(
            s.check_plausible(&bounds, now, true),
            Err(InvalidMessage::Implausible { field: "base_twist", index, .. }) if index == i
        ));
    }
    // Entries past dof are not looked at.
    let mut s = good;
    s.q[3] = 1e300;
    assert_eq!(s.check_plausible(&bounds, now, true), Ok(()));
}

/// The contract page, read as a driver's author reads it.
const README: &str = include_str!("../README.md");

/// The page with every run of whitespace (line breaks too) as one space.
fn page() -> String {
    README.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The page states the value of `PROTOCOL_VERSION`, and it is the code's.
#[test]
fn readme_states_the_protocol_version() {
    let (_, after) = README
        .split_once("`PROTOCOL_VERSION` is **")
        .expect("the page states PROTOCOL_VERSION");
    let value: u32 = after
        .split("**")
        .next()
        .and_then(|v| v.trim().parse().ok())
        .expect("a number in bold");
    assert_eq!(value, PROTOCOL_VERSION);
}

/// A handshake built by hand from the page alone: the joint name fields filled, and the
/// hash computed as the page says (64-bit FNV-1a, its offset basis and prime, over the
/// first `dof` fields, all 32 bytes of each with the NUL padding, in message order). The
/// controller's side accepts it, and refuses it with one changed hash bit or with the hash
/// of the names without their padding.
#[test]
fn the_joint_name_hash_is_computable_from_the_readme() {
    for needle in [
        "offset basis `0xcbf29ce484222325`",
        "prime `0x100000001b3`",
        "`dof × 32` bytes",
        "the fields past `dof` (zero) are not hashed",
    ] {
        assert!(
            page().contains(needle),
            "the page no longer says {needle:?}"
        );
    }
    let fnv = |bytes: &mut dyn Iterator<Item = u8>| {
        bytes.fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
        })
    };
    let long = "x".repeat(JOINT_NAME_LEN);
    let joints = ["l_hip_yaw", "genou_droit_é", "j", long.as_str()];
    for dof in [0, 1, joints.len()] {
        let names = &joints[..dof];
        let controller = handshake(role::CONTROLLER, names, 0);
        let mut driver = Handshake::ZERO;
        driver.protocol_version = PROTOCOL_VERSION;
        driver.role = role::DRIVER;
        driver.dof = dof as u32;
        driver.flags = handshake_flags::FLOATING_BASE;
        driver.period_ns = 1_000_000;
        driver.session = 7;
        driver.robot_name[..5].copy_from_slice(b"robot");
        for (field, name) in driver.joint_names.iter_mut().zip(names) {
            field[..name.len()].copy_from_slice(name.as_bytes());
        }
        driver.joint_names_hash = fnv(&mut driver.joint_names[..dof].iter().flatten().copied());
        assert_eq!(controller.check_peer(&driver), Ok(()), "dof {dof}");

        let mut flipped = driver;
        flipped.joint_names_hash ^= 1;
        let err = controller.check_peer(&flipped).unwrap_err().to_string();
        assert!(err.contains("joint name hash"), "{err}");
        if dof > 0 {
            let mut unpadded = driver;
            unpadded.joint_names_hash = fnv(&mut names.iter().flat_map(|n| n.bytes()));
            assert!(controller.check_peer(&unpadded).is_err(), "dof {dof}");
        }
    }
}

/// The page's sentence on iceoryx2's wake-up deadline: a `notify()` more than the 50 ms
/// deadline after the previous one returns `Err(MissedDeadline)` and the notification is
/// delivered all the same; one right after the previous is `Ok`.
#[test]
fn a_late_notify_reports_missed_deadline_and_is_still_delivered() {
    use iceoryx2::port::notifier::NotifierNotifyError;
    use iceoryx2::prelude::*;
    use std::time::Duration;
    assert!(page().contains(
        "returns `Err(MissedDeadline)` whenever more than 50 ms passed since the previous \
         notification"
    ));
    let mut config = Config::default();
    let domain = format!("contract_deadline_{}", std::process::id());
    config.global.prefix = FileName::new(domain_prefix(&domain).as_bytes()).unwrap();
    let node = NodeBuilder::new()
        .config(&config)
        .create::<ipc::Service>()
        .unwrap();
    let deadline = Duration::from_millis(qos::WAKE_DEADLINE_MS);
    assert_eq!(deadline, Duration::from_millis(50));
    let wake = node
        .service_builder(&service::STATE_WAKE.try_into().unwrap())
        .event()
        .max_notifiers(qos::MAX_EVENT_PORTS)
        .max_listeners(qos::MAX_EVENT_PORTS)
        .max_nodes(qos::MAX_NODES)
        .deadline(deadline)
        .open_or_create()
        .unwrap();
    let listener = wake.listener_builder().create().unwrap();
    let notifier = wake.notifier_builder().create().unwrap();
    let delivered = || {
        let mut n = 0;
        listener.try_wait(|_| n += 1).unwrap();
        n
    };
    // The first notify may come late after the service's creation; the second is on time.
    let _ = notifier.notify();
    assert!(notifier.notify().is_ok());
    assert!(delivered() >= 1);
    std::thread::sleep(deadline + Duration::from_millis(30));
    assert!(matches!(
        notifier.notify(),
        Err(NotifierNotifyError::MissedDeadline)
    ));
    assert_eq!(delivered(), 1, "the late notification is delivered");
    drop((listener, notifier, wake, node));
    // iceoryx2 leaves a domain's management file behind.
    let prefix = domain_prefix(&domain);
    for root in ["/dev/shm", "/tmp/iceoryx2"] {
        for entry in std::fs::read_dir(root).into_iter().flatten().flatten() {
            if entry.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}
