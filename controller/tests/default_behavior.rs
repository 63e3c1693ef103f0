//! A user's own URDF runs without a behavior written first: with no `--behavior`,
//! wbc-controller picks one that fits the model and says which; with no base flag, a URDF
//! with sole frames floats and one without is welded to the world.

use controller::model::builtin::{ARM7_URDF, HUMANOID24_URDF};
use controller::model::{BaseKind, Model};
use controller::rt::default_behavior::default_behavior;
use controller::rt::options::base_from_soles;
use std::process::Command;

/// The humanoid without the paper's hand frame: a legged robot of the user's own.
fn humanoid_without_palm() -> String {
    let xml = HUMANOID24_URDF.replace("\"r_palm\"", "\"r_tool\"");
    assert_ne!(xml, HUMANOID24_URDF);
    xml
}

fn names(model: &Model, frames: &[usize]) -> Vec<String> {
    frames
        .iter()
        .map(|&f| model.frames[f].name.clone())
        .collect()
}

#[test]
fn sole_frames_are_the_links_named_sole_less_their_corners() {
    let h = Model::from_urdf_str(HUMANOID24_URDF, BaseKind::Floating).unwrap();
    assert_eq!(names(&h, &h.sole_frames()), ["l_sole", "r_sole"]);
    let renamed = HUMANOID24_URDF
        .replace("\"l_sole", "\"left_sole_link")
        .replace("\"r_sole", "\"Right_Sole");
    let t = Model::from_urdf_str(&renamed, BaseKind::Floating).unwrap();
    assert_eq!(
        names(&t, &t.sole_frames()),
        ["left_sole_link", "Right_Sole"]
    );
    let arm = Model::from_urdf_str(ARM7_URDF, BaseKind::Floating).unwrap();
    assert!(arm.sole_frames().is_empty());
}

#[test]
fn the_default_behavior_fits_the_model() {
    // The humanoid: the paper's Eq. 31, as before.
    let h = Model::from_urdf_str(HUMANOID24_URDF, BaseKind::Floating).unwrap();
    let (b, why) = default_behavior(&h).unwrap();
    assert_eq!(b.name, "paper-eq31-cog-first");
    assert!(why.contains("paper-eq31"), "{why}");
    // Any fixed base (the humanoid welded too): joint limits | posture hold.
    for xml in [ARM7_URDF, HUMANOID24_URDF] {
        let m = Model::from_urdf_str(xml, BaseKind::Fixed).unwrap();
        let (b, why) = default_behavior(&m).unwrap();
        assert_eq!(b.name, "hold");
        assert_eq!(b.hierarchy.levels.len(), 2);
        assert!(why.contains("'hold'") && why.contains("fixed"), "{why}");
    }
    // A floating robot with soles but not the paper's frames: it stands on its soles.
    let m = Model::from_urdf_str(&humanoid_without_palm(), BaseKind::Floating).unwrap();
    let (b, why) = default_behavior(&m).unwrap();
    assert_eq!(b.name, "stand");
    assert_eq!(b.hierarchy.levels.len(), 2);
    assert!(why.contains("l_sole, r_sole"), "{why}");
    // Floating with nothing to stand on: refused, saying what to do.
    let m = Model::from_urdf_str(ARM7_URDF, BaseKind::Floating).unwrap();
    let err = default_behavior(&m).err().expect("refused").to_string();
    assert!(
        err.contains("no sole frame") && err.contains("--fixed-base"),
        "{err}"
    );
}

#[test]
fn with_no_base_flag_the_soles_decide() {
    let arm = Model::from_urdf_str(ARM7_URDF, BaseKind::Floating).unwrap();
    let (m, note) = base_from_soles(arm, ARM7_URDF).unwrap();
    assert!(!m.is_floating());
    assert!(
        note.contains("welded") && note.contains("--floating-base"),
        "{note}"
    );
    let h = Model::from_urdf_str(HUMANOID24_URDF, BaseKind::Floating).unwrap();
    let (m, note) = base_from_soles(h, HUMANOID24_URDF).unwrap();
    assert!(m.is_floating());
    assert!(note.contains("l_sole, r_sole"), "{note}");
}

/// wbc-controller's standard error for `args`, run until its handshake times out.
fn controller_stderr(tag: &str, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_wbc-controller"))
        .args(["--domain", &format!("defbeh_{tag}_{}", std::process::id())])
        .args(["--handshake-timeout-s", "0.2", "--no-mlock"])
        .args(args)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .expect("running wbc-controller");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn wbc_controller_on_a_users_urdf_says_what_it_picked() {
    let dir = std::env::temp_dir().join(format!("wbc-defbeh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let arm = dir.join("arm.urdf");
    std::fs::write(&arm, ARM7_URDF).unwrap();
    let legged = dir.join("legged.urdf");
    std::fs::write(&legged, humanoid_without_palm()).unwrap();
    let arm = arm.to_str().unwrap();
    let legged = legged.to_str().unwrap();

    // An arm, no flags: welded, holding.
    let err = controller_stderr("arm", &["--urdf", arm]);
    assert!(err.contains("welded to the world"), "{err}");
    assert!(err.contains("no --behavior given: running 'hold'"), "{err}");
    assert!(err.contains("waiting for a driver"), "{err}");
    // A legged robot, no flags: floating, standing on its soles.
    let err = controller_stderr("legged", &["--urdf", legged]);
    assert!(err.contains("a floating base, standing on"), "{err}");
    assert!(
        err.contains("no --behavior given: running 'stand' (supports l_sole, r_sole"),
        "{err}"
    );
    assert!(err.contains("waiting for a driver"), "{err}");
    // The arm floated on purpose: one error saying what to do.
    let err = controller_stderr("floating_arm", &["--urdf", arm, "--floating-base"]);
    assert!(
        err.contains("error") && err.contains("no sole frame") && err.contains("--fixed-base"),
        "{err}"
    );
    assert!(!err.contains("waiting for a driver"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
