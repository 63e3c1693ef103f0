//! The control law: behavioral primitives, the prioritized hierarchy of Sec. 4, and the
//! support-consistent reduction for a floating base.

pub mod anchor;
pub mod behavior;
pub mod contact;
pub mod gravity_pd;
pub mod hierarchy;
pub mod law;
pub mod live;
pub mod primitive;
mod qp;
pub mod saturation;
mod space;
pub mod spec;
pub mod support;

pub use behavior::Behavior;
pub use hierarchy::{Fade, Hierarchy, LevelReport};
pub use live::{Change, ChangeError, WholeBody};
pub use primitive::{Gains, GoalSource, Primitive, PrimitiveKind, TaskRows};
pub use spec::SpecError;
pub use support::SupportSpace;
