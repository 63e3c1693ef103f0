//! The behavior `wbc-controller` runs when none is named, chosen to fit the model so that
//! a user's own URDF runs without writing a behavior first:
//!
//! * the frames of the paper's Section 5 (`l_sole`, `r_sole`, `r_palm`) on a floating
//!   base (the built-in humanoid): `paper-eq31`;
//! * a fixed base: `hold` (joint limits | a posture holding where the robot started);
//! * a floating base with sole frames ([`Model::sole_frames`]): `stand`, the same two
//!   levels with those soles as the supports;
//! * a floating base with nothing to stand on: refused, saying what to do.

use super::behavior_server::load_behavior;
use crate::control::behavior::Behavior;
use crate::control::spec::SpecError;
use crate::model::Model;

/// The frames the paper's behaviors name.
const PAPER_FRAMES: [&str; 3] = ["l_sole", "r_sole", "r_palm"];

/// The `stand` behavior's levels, after its name and supports: `hold`'s.
const STAND_LEVELS: &str = r#"
damping = 1.0     # N·m·s/rad, on the residual null space
blend = 0.05      # s

[[level]]
[[level.primitive]]
name = "jlc"
kind = "joint_limits"
activation = 0.1
buffer = 0.05
kp = 400.0
kv = 40.0
v_max = 1.0

[[level]]
[[level.primitive]]
name = "posture"
kind = "posture"
goal = "current"
kp = 100.0
kv = 20.0
v_max = 1.0
"#;

/// The `stand` behavior file for a floating-base model on `soles` (frame names).
pub fn stand_toml(soles: &[&str]) -> String {
    let list: Vec<String> = soles
        .iter()
        .map(|s| toml::Value::String(s.to_string()).to_string())
        .collect();
    format!(
        "name = \"stand\"\n\
         description = \"Standing on the soles: joint limits, then a posture holding the \
         configuration of the first cycle\"\n\
         supports = [{}]\n{STAND_LEVELS}",
        list.join(", ")
    )
}

/// The default behavior for `model` and a line saying which and why.
pub fn default_behavior(model: &Model) -> Result<(Behavior, String), SpecError> {
    let has = |name: &str| model.frame_id(name).is_some();
    if model.is_floating() && PAPER_FRAMES.iter().all(|f| has(f)) {
        let b = load_behavior(model, "paper-eq31")?;
        return Ok((
            b,
            "'paper-eq31' (joint limits | COG | right hand | posture, on l_sole and r_sole): \
             the model has the paper's frames"
                .into(),
        ));
    }
    if !model.is_floating() {
        let b = load_behavior(model, "hold")?;
        return Ok((
            b,
            "'hold' (joint limits | posture held where it started): the base is fixed".into(),
        ));
    }
    let soles = model.sole_frame_names();
    if soles.is_empty() {
        return Err(SpecError {
            origin: "default behavior".into(),
            line: 0,
            column: 0,
            message: "the base floats and the model has no sole frame (a link named *sole*) \
                      to stand on: weld the base with --fixed-base, or give --behavior a file \
                      that names its supports"
                .into(),
        });
    }
    let b = Behavior::from_toml_str(model, &stand_toml(&soles), "stand")?;
    let why = format!(
        "'stand' (supports {} | joint limits | posture held where it started): the base \
         floats and these are its sole frames",
        soles.join(", ")
    );
    Ok((b, why))
}
