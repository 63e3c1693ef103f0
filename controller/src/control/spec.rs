//! Behaviors as data: a TOML file lists the levels, top first, and the primitives of each
//! level (shared priority, Eq. 30) with their gains and goals. Every error names the line
//! and the key it is about. The format is documented in the README ("Behavior files").

use super::behavior::{Behavior, PaperOrder, BUILTIN, PAPER_EQ29, PAPER_EQ31};
use super::contact::{Contact, ContactSpec, Sole};
use super::hierarchy::{Fade, Hierarchy};
use super::primitive::{Gains, GoalSource, Primitive, PrimitiveKind, Reach};
use super::support::SupportSpace;
use crate::model::Model;
use nalgebra::{Rotation3, UnitQuaternion};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::ops::Range;
use toml::Spanned;

impl std::fmt::Display for SpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.origin, self.message)
        } else {
            write!(
                f,
                "{}:{}:{}: {}",
                self.origin, self.line, self.column, self.message
            )
        }
    }
}

impl std::error::Error for SpecError {}

/// A behavior file that cannot be used, with where and why.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecError {
    /// File name (or `<string>`).
    pub origin: String,
    /// 1-based line and column of the offending key or value.
    pub line: usize,
    pub column: usize,
    pub message: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpec {
    name: Spanned<String>,
    #[serde(default)]
    description: String,
    #[serde(default)]
    supports: Option<Spanned<Vec<Spanned<String>>>>,
    #[serde(default)]
    damping: Option<Spanned<f64>>,
    #[serde(default)]
    blend: Option<Spanned<f64>>,
    #[serde(default)]
    torque_limits: Option<bool>,
    #[serde(default)]
    fade: Option<Spanned<FadeSpec>>,
    #[serde(default)]
    contact: Option<Spanned<ContactFileSpec>>,
    #[serde(default)]
    pose: BTreeMap<String, Spanned<PoseSpec>>,
    level: Spanned<Vec<Spanned<LevelSpec>>>,
}

/// A named pose: joint name = position (rad or m); unlisted joints at mid-range.
type PoseSpec = BTreeMap<Spanned<String>, Spanned<f64>>;

/// `[contact]`: the supports' wrench cones (default: on, when every support is a sole
/// with corner frames).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactFileSpec {
    #[serde(default = "yes")]
    enabled: bool,
    mu: Option<Spanned<f64>>,
    min_normal: Option<Spanned<f64>>,
    cop_margin: Option<Spanned<f64>>,
    anchor_force: Option<Spanned<f64>>,
    anchor_moment: Option<Spanned<f64>>,
}

fn yes() -> bool {
    true
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FadeSpec {
    lo: f64,
    hi: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LevelSpec {
    primitive: Vec<Spanned<PrimitiveSpec>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PrimitiveSpec {
    name: Spanned<String>,
    kind: Spanned<String>,
    kp: Spanned<f64>,
    kv: Spanned<f64>,
    v_max: Option<Spanned<f64>>,
    a_max: Option<Spanned<f64>>,
    reach: Option<Spanned<f64>>,
    reach_from: Option<Spanned<String>>,
    #[serde(default)]
    enabled: Option<bool>,
    frame: Option<Spanned<String>>,
    goal: Option<Spanned<toml::Value>>,
    horizontal: Option<bool>,
    activation: Option<Spanned<f64>>,
    buffer: Option<Spanned<f64>>,
    lead: Option<Spanned<f64>>,
    brake: Option<Spanned<f64>>,
    release: Option<Spanned<f64>>,
    /// Replaced by `lead`; kept to say so.
    a_stop: Option<Spanned<f64>>,
    /// Replaced by `buffer`; kept to say so.
    hysteresis: Option<Spanned<f64>>,
}

/// Reads behavior files for one model.
struct Reader<'a> {
    model: &'a Model,
    text: &'a str,
    origin: &'a str,
}

impl Reader<'_> {
    fn error(&self, span: Range<usize>, message: impl Into<String>) -> SpecError {
        let before = &self.text[..span.start.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        SpecError {
            origin: self.origin.to_string(),
            line,
            column,
            message: message.into(),
        }
    }

    fn positive(&self, x: &Spanned<f64>, key: &str) -> Result<f64, SpecError> {
        let v = *x.get_ref();
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.error(
                x.span(),
                format!("`{key}` must be a positive number, not {v}"),
            ))
        }
    }

    /// A joint-limit row's `brake`: positive, and enough to stop every bounded joint from its
    /// velocity limit v within the distance at which its row is engaged in full,
    /// activation + v·lead (v² / (2·brake) no more than that).
    fn brake(&self, x: &Spanned<f64>, activation: f64, lead: f64) -> Result<f64, SpecError> {
        let brake = self.positive(x, "brake")?;
        let model = self.model;
        // The joint that needs the most.
        let worst = (model.joint_names.iter().zip(&model.limits))
            .filter(|(_, l)| l.lower.is_finite() && l.upper.is_finite())
            .filter(|(_, l)| l.velocity.is_finite() && l.velocity > 0.0)
            .map(|(name, l)| {
                let reach = activation + l.velocity * lead;
                (
                    name,
                    l.velocity,
                    reach,
                    l.velocity * l.velocity / (2.0 * reach),
                )
            })
            .max_by(|a, b| a.3.total_cmp(&b.3));
        if let Some((name, v, reach, needed)) = worst {
            if brake < needed {
                return Err(self.error(
                    x.span(),
                    format!(
                        "`brake` = {brake} cannot stop `{name}` from its velocity limit {v} \
                         within activation + velocity · lead = {reach:.3}: it needs at least \
                         {needed:.1}"
                    ),
                ));
            }
        }
        Ok(brake)
    }

    fn non_negative(&self, x: &Spanned<f64>, key: &str) -> Result<f64, SpecError> {
        let v = *x.get_ref();
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.error(x.span(), format!("`{key}` must be ≥ 0, not {v}")))
        }
    }

    fn frame(&self, name: &Spanned<String>) -> Result<crate::model::FrameId, SpecError> {
        self.model.frame_id(name.get_ref()).ok_or_else(|| {
            self.error(
                name.span(),
                format!("the model has no frame '{}'", name.get_ref()),
            )
        })
    }

    fn numbers(&self, goal: &Spanned<toml::Value>) -> Option<Vec<f64>> {
        let arr = goal.get_ref().as_array()?;
        arr.iter()
            .map(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
            .collect::<Option<Vec<f64>>>()
            .filter(|v| v.iter().all(|x| x.is_finite()))
    }

    fn primitive(
        &self,
        spec: &Spanned<PrimitiveSpec>,
        supports: &[crate::model::FrameId],
        poses: &BTreeMap<String, Vec<f64>>,
    ) -> Result<Primitive, SpecError> {
        let p = spec.get_ref();
        let at = spec.span();
        let gains = Gains {
            kp: self.positive(&p.kp, "kp")?,
            kv: self.positive(&p.kv, "kv")?,
            v_max: match &p.v_max {
                Some(v) => self.positive(v, "v_max")?,
                None => f64::INFINITY,
            },
        };
        let kind_name = p.kind.get_ref().as_str();
        let unexpected = |key: &str, present: bool| -> Result<(), SpecError> {
            if present {
                Err(self.error(
                    at.clone(),
                    format!("key `{key}` does not apply to a primitive of kind `{kind_name}`"),
                ))
            } else {
                Ok(())
            }
        };
        let kind = match kind_name {
            "joint_limits" => {
                unexpected("frame", p.frame.is_some())?;
                unexpected("goal", p.goal.is_some())?;
                unexpected("horizontal", p.horizontal.is_some())?;
                if let Some(h) = &p.hysteresis {
                    return Err(self.error(
                        h.span(),
                        "`hysteresis` is gone: joint limits now fade in over `buffer` \
                         (rad or m beyond `activation`; default activation / 2)",
                    ));
                }
                if let Some(a) = &p.a_stop {
                    return Err(self.error(
                        a.span(),
                        "`a_stop` is gone: a joint closing on its limit now engages by the \
                         distance it has left after `lead` seconds (the paper files: 0.06)",
                    ));
                }
                let missing = || self.error(at.clone(), "`joint_limits` needs `activation`");
                let activation =
                    self.positive(p.activation.as_ref().ok_or_else(missing)?, "activation")?;
                let lead = match &p.lead {
                    Some(t) => self.non_negative(t, "lead")?,
                    None => 0.0,
                };
                let brake = match &p.brake {
                    Some(b) => self.brake(b, activation, lead)?,
                    None => f64::INFINITY,
                };
                PrimitiveKind::JointLimits {
                    activation,
                    buffer: match &p.buffer {
                        Some(b) => self.positive(b, "buffer")?,
                        None => 0.5 * activation,
                    },
                    lead,
                    brake,
                    release: match &p.release {
                        Some(t) => self.non_negative(t, "release")?,
                        None => 0.0,
                    },
                }
            }
            "cog" => {
                unexpected("frame", p.frame.is_some())?;
                PrimitiveKind::Cog {
                    horizontal: p.horizontal.unwrap_or(true),
                }
            }
            "frame_position" | "frame_orientation" => {
                let name = p.frame.as_ref().ok_or_else(|| {
                    self.error(at.clone(), format!("`{kind_name}` needs `frame`"))
                })?;
                let frame = self.frame(name)?;
                if kind_name == "frame_position" {
                    PrimitiveKind::FramePosition { frame }
                } else {
                    PrimitiveKind::FrameOrientation { frame }
                }
            }
            "posture" => {
                unexpected("frame", p.frame.is_some())?;
                PrimitiveKind::Posture
            }
            other => {
                return Err(self.error(
                    p.kind.span(),
                    format!(
                        "unknown primitive kind `{other}` (expected joint_limits, cog, \
                         frame_position, frame_orientation or posture)"
                    ),
                ))
            }
        };
        if !matches!(kind, PrimitiveKind::JointLimits { .. }) {
            unexpected("activation", p.activation.is_some())?;
            unexpected("buffer", p.buffer.is_some())?;
            unexpected("lead", p.lead.is_some())?;
            unexpected("brake", p.brake.is_some())?;
            unexpected("release", p.release.is_some())?;
            unexpected("a_stop", p.a_stop.is_some())?;
            unexpected("hysteresis", p.hysteresis.is_some())?;
        }
        if !matches!(kind, PrimitiveKind::Cog { .. }) {
            unexpected("horizontal", p.horizontal.is_some())?;
        }
        if let (PrimitiveKind::JointLimits { .. }, Some(a)) = (&kind, &p.a_max) {
            return Err(self.error(
                a.span(),
                "`a_max` does not apply to `joint_limits`: the limits are never bounded",
            ));
        }
        let len = Primitive::goal_len(&kind, self.model);
        let mut source = GoalSource::Given;
        let goal = match &p.goal {
            None if matches!(kind, PrimitiveKind::JointLimits { .. }) => vec![],
            None if kind == PrimitiveKind::Posture => Primitive::mid_range(self.model),
            None => return Err(self.error(at, format!("`{kind_name}` needs a `goal`"))),
            Some(g) => match g.get_ref().as_str() {
                Some("current") => {
                    source = GoalSource::Current;
                    vec![0.0; len]
                }
                Some("mid_range") if kind == PrimitiveKind::Posture => {
                    Primitive::mid_range(self.model)
                }
                Some("feet_center") if matches!(kind, PrimitiveKind::Cog { .. }) => {
                    if supports.is_empty() {
                        return Err(self.error(g.span(), "goal \"feet_center\" needs `supports`"));
                    }
                    source = GoalSource::Between(supports.to_vec());
                    vec![0.0; len]
                }
                Some(pose) if kind == PrimitiveKind::Posture => {
                    poses.get(pose).cloned().ok_or_else(|| {
                        self.error(
                            g.span(),
                            format!(
                                "no pose named '{pose}' (define it under [pose.{pose}], or use \
                                 \"mid_range\" or \"current\")"
                            ),
                        )
                    })?
                }
                Some(word) => {
                    return Err(self.error(
                        g.span(),
                        format!("goal \"{word}\" is not understood for kind `{kind_name}`"),
                    ))
                }
                None => self.goal_values(g, &kind, len)?,
            },
        };
        let mut prim = Primitive::new(self.model, p.name.get_ref(), kind, gains, goal);
        prim.goal_source = source;
        prim.enabled = p.enabled.unwrap_or(true);
        if let Some(a) = &p.a_max {
            prim.a_max = self.positive(a, "a_max")?;
        }
        prim.reach = match (&p.reach, &p.reach_from) {
            (None, None) => None,
            (Some(radius), Some(from))
                if matches!(prim.kind, PrimitiveKind::FramePosition { .. }) =>
            {
                Some(Reach {
                    from: self.frame(from)?,
                    radius: self.positive(radius, "reach")?,
                })
            }
            (Some(_), Some(_)) => {
                return Err(self.error(
                    at,
                    format!("`reach` applies to `frame_position` only, not to `{kind_name}`"),
                ))
            }
            (Some(r), None) => {
                return Err(self.error(
                    r.span(),
                    "`reach` needs `reach_from` (the frame it is measured from)",
                ))
            }
            (None, Some(f)) => {
                return Err(self.error(f.span(), "`reach_from` needs `reach` (the radius, m)"))
            }
        };
        Ok(prim)
    }

    /// A goal given as numbers: a point, roll-pitch-yaw or a quaternion xyzw, joint positions.
    fn goal_values(
        &self,
        g: &Spanned<toml::Value>,
        kind: &PrimitiveKind,
        len: usize,
    ) -> Result<Vec<f64>, SpecError> {
        let values = self
            .numbers(g)
            .ok_or_else(|| self.error(g.span(), "`goal` must be an array of finite numbers"))?;
        if let PrimitiveKind::FrameOrientation { .. } = kind {
            let rot = match values.len() {
                3 => Rotation3::from_euler_angles(values[0], values[1], values[2]),
                4 => {
                    let q = nalgebra::Quaternion::new(values[3], values[0], values[1], values[2]);
                    if q.norm() < 1e-9 {
                        return Err(self.error(g.span(), "the goal quaternion is zero"));
                    }
                    UnitQuaternion::from_quaternion(q).to_rotation_matrix()
                }
                n => {
                    return Err(self.error(
                        g.span(),
                        format!(
                            "an orientation goal is [roll, pitch, yaw] or a quaternion \
                             [x, y, z, w], not {n} numbers"
                        ),
                    ))
                }
            };
            let m = rot.matrix();
            return Ok((0..9).map(|i| m[(i / 3, i % 3)]).collect());
        }
        if values.len() != len {
            return Err(self.error(
                g.span(),
                format!("`goal` needs {len} numbers here, got {}", values.len()),
            ));
        }
        if *kind == PrimitiveKind::Posture {
            for (j, (&x, l)) in values.iter().zip(&self.model.limits).enumerate() {
                if x < l.lower || x > l.upper {
                    return Err(self.error(
                        g.span(),
                        format!(
                            "posture goal {x} of joint '{}' is outside its limits [{}, {}]",
                            self.model.joint_names[j], l.lower, l.upper
                        ),
                    ));
                }
            }
        }
        Ok(values)
    }

    /// The supports' soles and cone margins: `[contact]` as given, or by default every
    /// support that has sole corner frames (none when one lacks them).
    fn contact(
        &self,
        file: &FileSpec,
        supports: &[crate::model::FrameId],
    ) -> Result<Option<(Vec<Sole>, ContactSpec)>, SpecError> {
        let model = self.model;
        let given = file.contact.as_ref();
        if supports.is_empty() || given.is_some_and(|c| !c.get_ref().enabled) {
            return Ok(None);
        }
        let mut soles = Vec::new();
        for &f in supports {
            match Sole::of(model, f) {
                Some(sole) => soles.push(sole),
                None => {
                    let Some(c) = given else {
                        return Ok(None);
                    };
                    return Err(self.error(
                        c.span(),
                        format!(
                            "`[contact]` needs each support to be a sole with corner frames '{0}_fl', '{0}_fr', '{0}_bl', '{0}_br' on its body",
                            model.frames[f].name
                        ),
                    ));
                }
            }
        }
        let mut spec = ContactSpec::default();
        if let Some(c) = given {
            let c = c.get_ref();
            if let Some(x) = &c.mu {
                spec.mu = self.non_negative(x, "mu")?;
            }
            if let Some(x) = &c.min_normal {
                spec.min_normal = self.non_negative(x, "min_normal")?;
            }
            if let Some(x) = &c.cop_margin {
                spec.cop_margin = self.non_negative(x, "cop_margin")?;
                if soles
                    .iter()
                    .any(|s| spec.cop_margin >= s.half[0].min(s.half[1]))
                {
                    return Err(self.error(
                        x.span(),
                        "`cop_margin` leaves no sole: it must be below half the sole's width",
                    ));
                }
            }
            if let Some(x) = &c.anchor_force {
                spec.anchor_force = self.non_negative(x, "anchor_force")?;
            }
            if let Some(x) = &c.anchor_moment {
                spec.anchor_moment = self.non_negative(x, "anchor_moment")?;
            }
        }
        Ok(Some((soles, spec)))
    }

    fn behavior(&self, file: FileSpec) -> Result<Behavior, SpecError> {
        let model = self.model;
        let mut supports = Vec::new();
        if let Some(list) = &file.supports {
            if !model.is_floating() && !list.get_ref().is_empty() {
                return Err(self.error(
                    list.span(),
                    "`supports` need a floating-base model (this one is fixed to the world)",
                ));
            }
            for name in list.get_ref() {
                supports.push(self.frame(name)?);
            }
        } else if model.is_floating() {
            return Err(self.error(
                0..0,
                "a floating-base model needs `supports` (the frames in contact, e.g. the soles)",
            ));
        }
        let mut poses = BTreeMap::new();
        for (pose, joints) in &file.pose {
            let mut q = Primitive::mid_range(model);
            for (joint, value) in joints.get_ref() {
                let j = model
                    .joint_names
                    .iter()
                    .position(|n| n == joint.get_ref())
                    .ok_or_else(|| {
                        self.error(
                            joint.span(),
                            format!(
                                "pose '{pose}': the model has no joint '{}'",
                                joint.get_ref()
                            ),
                        )
                    })?;
                let (x, l) = (*value.get_ref(), model.limits[j]);
                if !(l.lower..=l.upper).contains(&x) {
                    return Err(self.error(
                        value.span(),
                        format!(
                            "pose '{pose}': {x} is outside the limits [{}, {}] of joint '{}'",
                            l.lower,
                            l.upper,
                            joint.get_ref()
                        ),
                    ));
                }
                q[j] = x;
            }
            poses.insert(pose.clone(), q);
        }
        let mut prims: Vec<Primitive> = Vec::new();
        let mut levels = Vec::new();
        if file.level.get_ref().is_empty() {
            return Err(self.error(file.level.span(), "a behavior needs at least one level"));
        }
        for level in file.level.get_ref() {
            let mut ids = Vec::new();
            if level.get_ref().primitive.is_empty() {
                return Err(self.error(
                    level.span(),
                    "a level needs at least one [[level.primitive]]",
                ));
            }
            for spec in &level.get_ref().primitive {
                let prim = self.primitive(spec, &supports, &poses)?;
                if prims.iter().any(|p| p.name == prim.name) {
                    return Err(self.error(
                        spec.get_ref().name.span(),
                        format!("a primitive named '{}' already exists", prim.name),
                    ));
                }
                let jlc = |p: &Primitive| matches!(p.kind, PrimitiveKind::JointLimits { .. });
                if jlc(&prim) && level.get_ref().primitive.len() > 1 {
                    return Err(self.error(
                        spec.get_ref().kind.span(),
                        "`joint_limits` needs a level of its own (its rows are ordered one by \
                         one by how far each is engaged: docs/continuity.md)",
                    ));
                }
                if jlc(&prim) && prims.iter().any(jlc) {
                    return Err(self.error(
                        spec.get_ref().kind.span(),
                        "a behavior has at most one `joint_limits` primitive (its rows fade \
                         in and out on one level)",
                    ));
                }
                ids.push(prims.len());
                prims.push(prim);
            }
            levels.push(ids);
        }
        let contact = self.contact(&file, &supports)?;
        let support = (!supports.is_empty()).then(|| SupportSpace::new(model, supports));
        let mut hierarchy = Hierarchy::new(model, prims, levels, support);
        hierarchy.contact =
            contact.map(|(soles, spec)| Contact::new(model, soles, spec, hierarchy.parts.ncols()));
        if let Some(d) = &file.damping {
            hierarchy.damping = self.non_negative(d, "damping")?;
        }
        if let Some(f) = &file.fade {
            let FadeSpec { lo, hi } = *f.get_ref();
            if !(lo > 0.0 && hi > lo && hi < 1.0) {
                return Err(self.error(f.span(), "`fade` needs 0 < lo < hi < 1"));
            }
            hierarchy.fade = Fade { lo, hi };
        }
        let blend = match &file.blend {
            Some(b) => self.non_negative(b, "blend")?,
            None => Behavior::DEFAULT_BLEND,
        };
        Ok(Behavior {
            name: file.name.into_inner(),
            description: file.description,
            hierarchy,
            blend,
            torque_limits: file.torque_limits.unwrap_or(true),
        })
    }
}

impl Behavior {
    /// Parse a behavior file's text for `model` (`origin` names it in errors).
    pub fn from_toml_str(model: &Model, text: &str, origin: &str) -> Result<Self, SpecError> {
        parse(model, text, origin)
    }

    /// Read a behavior file for `model`.
    pub fn from_file(model: &Model, path: &std::path::Path) -> Result<Self, SpecError> {
        load(model, path)
    }

    /// A built-in behavior by name (see [`BUILTIN`]) or else a file path.
    pub fn builtin_or_file(model: &Model, name_or_path: &str) -> Result<Self, SpecError> {
        match BUILTIN.iter().find(|(name, _)| *name == name_or_path) {
            Some((name, text)) => parse(model, text, name),
            None => load(model, std::path::Path::new(name_or_path)),
        }
    }
}

/// The paper's Section 5 behavior on `model` (which needs the frames `l_sole`, `r_sole` and
/// `r_palm`): joint limits on top, the COG over the feet centre, the right hand to the
/// file's target, a symmetry posture, both feet as supports.
pub fn paper_sec5(model: &Model, order: PaperOrder) -> Result<Behavior, SpecError> {
    match order {
        PaperOrder::Shared => parse(model, PAPER_EQ29, "paper-eq29"),
        PaperOrder::CogFirst => parse(model, PAPER_EQ31, "paper-eq31"),
    }
}

/// Parse and check a behavior file's text for `model`; `origin` names it in errors.
pub fn parse(model: &Model, text: &str, origin: &str) -> Result<Behavior, SpecError> {
    let reader = Reader {
        model,
        text,
        origin,
    };
    let file: FileSpec = toml::from_str(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let mut message = e.message().trim().to_string();
        // Type errors point at the value; name its key from the source line.
        let line = text[..span.start.min(text.len())]
            .rsplit('\n')
            .next()
            .unwrap_or("");
        if let Some((key, _)) = line.split_once('=') {
            let key = key.trim();
            if !key.is_empty() && !message.contains(&format!("`{key}`")) {
                message = format!("key `{key}`: {message}");
            }
        }
        reader.error(span, message)
    })?;
    reader.behavior(file)
}

/// Read and parse a behavior file.
pub fn load(model: &Model, path: &std::path::Path) -> Result<Behavior, SpecError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| SpecError {
        origin: origin.clone(),
        line: 0,
        column: 0,
        message: format!("cannot read the file: {e}"),
    })?;
    parse(model, &text, &origin)
}
