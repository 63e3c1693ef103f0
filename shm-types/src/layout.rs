//! Byte layout of every message, from `offset_of!`: the source of the tables in
//! `README.md` (a test fails when the README drifts from the code).

use crate::{BehaviorCommand, BehaviorReply, Command, Diagnostics, FootContact, Handshake, State};
use core::mem::{offset_of, size_of};

/// One field of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    pub name: &'static str,
    pub offset: usize,
    pub size: usize,
    pub ty: &'static str,
    pub meaning: &'static str,
}

/// A message type: its iceoryx2 type name, size, alignment and fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Message {
    pub rust_name: &'static str,
    pub type_name: &'static str,
    pub size: usize,
    pub align: usize,
    pub fields: &'static [Field],
}

const fn size_of_field<T, F>(_: fn(&T) -> &F) -> usize {
    size_of::<F>()
}

macro_rules! field {
    ($t:ty, $f:ident, $ty:literal, $meaning:literal) => {
        Field {
            name: stringify!($f),
            offset: offset_of!($t, $f),
            size: size_of_field::<$t, _>(|s: &$t| &s.$f),
            ty: $ty,
            meaning: $meaning,
        }
    };
}

macro_rules! message {
    ($t:ty, $type_name:literal, [$($f:ident, $ty:literal, $meaning:literal;)*]) => {
        Message {
            rust_name: stringify!($t),
            type_name: $type_name,
            size: size_of::<$t>(),
            align: core::mem::align_of::<$t>(),
            fields: {
                const FIELDS: &[Field] = &[$(field!($t, $f, $ty, $meaning)),*];
                FIELDS
            },
        }
    };
}

/// Every message of the contract, in README order.
pub fn messages() -> [Message; 7] {
    [
        message!(State, "wbc::State/v1", [
            seq, "u64", "cycle k, from 0, +1 per cycle";
            session, "u64", "driver session (its handshake's)";
            stamp_ns, "u64", "CLOCK_MONOTONIC ns at publish";
            time, "f64", "plant time, s";
            dof, "u32", "actuated joints used in q, v, tau_applied";
            status, "u32", "status bits";
            hard_limit_contacts, "u32", "joints at a hard stop this cycle";
            _reserved, "u32", "zero";
            hard_limit_events, "u64", "hard-stop joint-cycles since start";
            missed_commands, "u64", "commands missed since start";
            base_pose, "[f64; 7]", "base position m (world), quaternion x y z w";
            base_twist, "[f64; 6]", "base linear m/s, angular rad/s (base frame)";
            q, "[f64; 64]", "joint positions, rad or m";
            v, "[f64; 64]", "joint velocities, rad/s or m/s";
            tau_applied, "[f64; 64]", "torque applied last cycle, N·m or N";
            feet, "[FootContact; 2]", "left, right foot";
        ]),
        message!(FootContact, "wbc::FootContact/v1", [
            wrench, "[f64; 6]", "force N, moment N·m about the sole origin, world axes";
            flags, "u32", "foot bits";
            _reserved, "u32", "zero";
        ]),
        message!(Command, "wbc::Command/v1", [
            seq, "u64", "seq of the state answered";
            session, "u64", "controller session (its handshake's)";
            state_stamp_ns, "u64", "stamp_ns of the state answered";
            state_received_ns, "u64", "CLOCK_MONOTONIC ns when the controller took it";
            stamp_ns, "u64", "CLOCK_MONOTONIC ns at publish";
            dof, "u32", "torques used in tau";
            mode, "u32", "0 normal, 1 safe";
            tau, "[f64; 64]", "joint torques, N·m or N";
        ]),
        message!(Handshake, "wbc::Handshake/v1", [
            protocol_version, "u32", "PROTOCOL_VERSION of the sender";
            role, "u32", "1 driver, 2 controller";
            dof, "u32", "actuated joints";
            flags, "u32", "bit 0 floating base, bit 1 lockstep";
            period_ns, "u64", "driver period ns (0: controller takes the driver's)";
            session, "u64", "random per process start";
            joint_names_hash, "u64", "FNV-1a 64 of the joint name fields";
            robot_name, "[u8; 64]", "UTF-8, NUL-padded";
            joint_names, "[[u8; 32]; 64]", "UTF-8, NUL-padded, message order";
        ]),
        message!(Diagnostics, "wbc::Diagnostics/v2", [
            seq, "u64", "seq of the state answered";
            stamp_ns, "u64", "CLOCK_MONOTONIC ns at publish";
            compute_ns, "u64", "state taken to torque ready, ns";
            state_age_ns, "u64", "state age when taken, ns";
            mode, "u32", "mode of the command sent";
            n_tasks, "u32", "entries used in task_error";
            n_levels, "u32", "entries used in level_*";
            _reserved, "u32", "zero";
            task_error, "[f64; 32]", "error norm per primitive";
            level_rank, "[u32; 16]", "kept rank per level";
            level_dim, "[u32; 16]", "rows per level";
            level_condition, "[f64; 16]", "condition of Λ⁻¹ per level";
            level_min_eigenvalue, "[f64; 16]", "smallest eigenvalue of Λ⁻¹ per level";
            contact, "u32", "bit 0 internal forces, 1 levels scaled, 2 infeasible, 3 support lost";
            n_supports, "u32", "entries used in support_*";
            level_scale, "[f64; 16]", "scale left on each level's motion (1 exact)";
            support_wrench, "[[f64; 6]; 2]", "ground on foot, N and N·m about the sole, world";
            support_normal, "[f64; 2]", "normal force along the sole z, N";
            support_cop_margin, "[f64; 2]", "CoP inside the nearest sole edge, m";
            support_friction_ratio, "[f64; 2]", "tangential / normal force";
        ]),
        message!(BehaviorCommand, "wbc::BehaviorCommand/v1", [
            seq, "u64", "+1 per command";
            kind, "u32", "behavior kind";
            level, "u32", "target level (move)";
            n_values, "u32", "entries used in values";
            _reserved, "u32", "zero";
            kp, "f64", "proportional gain, 1/s²";
            kd, "f64", "derivative gain, 1/s";
            v_max, "f64", "velocity saturation";
            values, "[f64; 16]", "goal";
            primitive, "[u8; 32]", "primitive name, UTF-8, NUL-padded";
            path, "[u8; 256]", "behavior file, UTF-8, NUL-padded";
        ]),
        message!(BehaviorReply, "wbc::BehaviorReply/v1", [
            seq, "u64", "seq of the command answered";
            ok, "u32", "1 applied or shown, 0 refused";
            _reserved, "u32", "zero";
            text, "[u8; 4096]", "what was done or why not, or the hierarchy (SHOW); UTF-8, NUL-padded";
        ]),
    ]
}

impl Message {
    /// The README table of this message (Markdown).
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "`{}` — type name `{}`, {} bytes, align {}\n\n| offset | size | field | type | meaning |\n|---:|---:|---|---|---|\n",
            self.rust_name, self.type_name, self.size, self.align
        );
        for f in self.fields {
            s.push_str(&format!(
                "| {} | {} | `{}` | `{}` | {} |\n",
                f.offset, f.size, f.name, f.ty, f.meaning
            ));
        }
        s
    }
}
