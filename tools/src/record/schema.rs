//! The CSV schema of a recording: column names (shared with `wbc plot`) and one row per
//! sample of each stream.

use iceoryx2::prelude::ZeroCopySend;
use shm_types::{Command, Diagnostics, State, MAX_FEET, MAX_LEVELS, MAX_TASKS};
use std::fmt::Debug;
use std::io::Write;

/// Column names shared by the recorder and `wbc plot`.
pub mod col {
    pub const SEQ: &str = "seq";
    pub const TIME: &str = "t_s";
    pub const STAMP: &str = "stamp_ns";
    pub const STATE_STAMP: &str = "state_stamp_ns";
    pub const STATE_RECEIVED: &str = "state_received_ns";
    pub const COMPUTE: &str = "compute_ns";
    pub const STATE_AGE: &str = "state_age_ns";
    pub const N_TASKS: &str = "n_tasks";
    pub const N_LEVELS: &str = "n_levels";
    /// Floating-base pose: position (m) then quaternion x, y, z, w.
    pub const BASE_POSE: [&str; 7] = [
        "base_x_m", "base_y_m", "base_z_m", "base_qx", "base_qy", "base_qz", "base_qw",
    ];
    /// Floating-base twist in the base frame: linear (m/s) then angular (rad/s).
    pub const BASE_TWIST: [&str; 6] = [
        "base_vx_m_s",
        "base_vy_m_s",
        "base_vz_m_s",
        "base_wx_rad_s",
        "base_wy_rad_s",
        "base_wz_rad_s",
    ];
    pub const FEET: [&str; super::MAX_FEET] = ["left_foot", "right_foot"];
    const WRENCH: [&str; 6] = ["fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm"];

    pub fn q(joint: &str) -> String {
        format!("q_{joint}_rad")
    }
    pub fn v(joint: &str) -> String {
        format!("v_{joint}_rad_s")
    }
    pub fn tau_applied(joint: &str) -> String {
        format!("tau_applied_{joint}_Nm")
    }
    pub fn tau(joint: &str) -> String {
        format!("tau_{joint}_Nm")
    }
    pub fn task_error(i: usize) -> String {
        format!("task{i}_error")
    }
    pub fn level_rank(i: usize) -> String {
        format!("level{i}_rank")
    }
    pub fn wrench(foot: &str) -> impl Iterator<Item = String> + '_ {
        WRENCH.iter().map(move |w| format!("{foot}_{w}"))
    }
}

/// Which columns a stream writes: fixed by the handshake and, for diagnostics, the first row.
#[derive(Debug, Clone, Copy)]
pub(super) struct Columns {
    pub dof: usize,
    pub floating: bool,
    pub tasks: usize,
    pub levels: usize,
}

/// A message type written as one CSV row per sample.
pub(super) trait Row: Debug + Copy + ZeroCopySend + 'static {
    fn seq(&self) -> u64;
    /// The columns, given the handshake's and the first row.
    fn columns(&self, base: Columns) -> Columns {
        base
    }
    fn header(c: &Columns, joints: &[String]) -> Vec<String>;
    /// Writes the row (no newline); false when it did not fit the columns.
    fn write(&self, c: &Columns, w: &mut impl Write) -> std::io::Result<bool>;
}

/// Writes `,x` for each value (shortest round-trip form).
fn floats(w: &mut impl Write, xs: &[f64]) -> std::io::Result<()> {
    xs.iter().try_for_each(|x| write!(w, ",{x:?}"))
}

impl Row for State {
    fn seq(&self) -> u64 {
        self.seq
    }

    fn header(c: &Columns, joints: &[String]) -> Vec<String> {
        let mut h: Vec<String> = [
            col::SEQ,
            col::TIME,
            col::STAMP,
            "status",
            "hard_limit_contacts",
            "hard_limit_events",
            "missed_commands",
        ]
        .map(String::from)
        .into();
        if c.floating {
            h.extend(
                col::BASE_POSE
                    .iter()
                    .chain(&col::BASE_TWIST)
                    .map(|s| s.to_string()),
            );
        }
        h.extend(joints.iter().map(|j| col::q(j)));
        h.extend(joints.iter().map(|j| col::v(j)));
        h.extend(joints.iter().map(|j| col::tau_applied(j)));
        for foot in col::FEET {
            h.extend(col::wrench(foot));
            h.push(format!("{foot}_flags"));
        }
        h
    }

    fn write(&self, c: &Columns, w: &mut impl Write) -> std::io::Result<bool> {
        write!(w, "{},{:?},{}", self.seq, self.time, self.stamp_ns)?;
        write!(
            w,
            ",{},{},{},{}",
            self.status, self.hard_limit_contacts, self.hard_limit_events, self.missed_commands
        )?;
        if c.floating {
            floats(w, &self.base_pose)?;
            floats(w, &self.base_twist)?;
        }
        for x in [&self.q, &self.v, &self.tau_applied] {
            floats(w, &x[..c.dof])?;
        }
        for f in &self.feet {
            floats(w, &f.wrench)?;
            write!(w, ",{}", f.flags)?;
        }
        Ok(true)
    }
}

impl Row for Command {
    fn seq(&self) -> u64 {
        self.seq
    }

    fn header(_: &Columns, joints: &[String]) -> Vec<String> {
        let mut h: Vec<String> = [
            col::SEQ,
            col::STAMP,
            col::STATE_STAMP,
            col::STATE_RECEIVED,
            "mode",
        ]
        .map(String::from)
        .into();
        h.extend(joints.iter().map(|j| col::tau(j)));
        h
    }

    fn write(&self, c: &Columns, w: &mut impl Write) -> std::io::Result<bool> {
        write!(
            w,
            "{},{},{},{},{}",
            self.seq, self.stamp_ns, self.state_stamp_ns, self.state_received_ns, self.mode
        )?;
        floats(w, &self.tau[..c.dof])?;
        Ok(true)
    }
}

impl Row for Diagnostics {
    fn seq(&self) -> u64 {
        self.seq
    }

    fn columns(&self, base: Columns) -> Columns {
        Columns {
            tasks: (self.n_tasks as usize).min(MAX_TASKS),
            levels: (self.n_levels as usize).min(MAX_LEVELS),
            ..base
        }
    }

    fn header(c: &Columns, _: &[String]) -> Vec<String> {
        let mut h: Vec<String> = [
            col::SEQ,
            col::STAMP,
            col::COMPUTE,
            col::STATE_AGE,
            "mode",
            col::N_TASKS,
            col::N_LEVELS,
        ]
        .map(String::from)
        .into();
        h.extend((0..c.tasks).map(col::task_error));
        for l in 0..c.levels {
            h.push(col::level_rank(l));
            h.push(format!("level{l}_dim"));
            h.push(format!("level{l}_condition"));
            h.push(format!("level{l}_min_eigenvalue"));
            h.push(format!("level{l}_scale"));
        }
        h.push("contact".into());
        for foot in col::FEET {
            for q in [
                "planned_normal_n",
                "planned_cop_margin_m",
                "planned_friction_ratio",
            ] {
                h.push(format!("{foot}_{q}"));
            }
        }
        h
    }

    fn write(&self, c: &Columns, w: &mut impl Write) -> std::io::Result<bool> {
        write!(
            w,
            "{},{},{},{},{},{},{}",
            self.seq,
            self.stamp_ns,
            self.compute_ns,
            self.state_age_ns,
            self.mode,
            self.n_tasks,
            self.n_levels
        )?;
        let (tasks, levels) = (self.n_tasks as usize, self.n_levels as usize);
        for i in 0..c.tasks {
            if i < tasks {
                write!(w, ",{:?}", self.task_error[i])?;
            } else {
                w.write_all(b",")?;
            }
        }
        for l in 0..c.levels {
            if l < levels {
                write!(
                    w,
                    ",{},{},{:?},{:?},{:?}",
                    self.level_rank[l],
                    self.level_dim[l],
                    self.level_condition[l],
                    self.level_min_eigenvalue[l],
                    self.level_scale[l]
                )?;
            } else {
                w.write_all(b",,,,,")?;
            }
        }
        write!(w, ",{}", self.contact)?;
        for i in 0..MAX_FEET {
            if i < self.n_supports as usize {
                write!(
                    w,
                    ",{:?},{:?},{:?}",
                    self.support_normal[i],
                    self.support_cop_margin[i],
                    self.support_friction_ratio[i]
                )?;
            } else {
                w.write_all(b",,,")?;
            }
        }
        Ok(tasks <= c.tasks && levels <= c.levels)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Columns {
        Columns {
            dof: 2,
            floating: true,
            tasks: 0,
            levels: 0,
        }
    }

    /// A row of every stream has as many fields as its header.
    #[test]
    fn rows_match_their_headers() {
        let joints = vec!["a".to_string(), "b".to_string()];
        let fields = |bytes: Vec<u8>| String::from_utf8(bytes).unwrap().split(',').count();
        let mut buf = Vec::new();
        let s = State::ZERO;
        assert!(s.write(&base(), &mut buf).unwrap());
        assert_eq!(fields(buf), State::header(&base(), &joints).len());

        let mut buf = Vec::new();
        assert!(Command::ZERO.write(&base(), &mut buf).unwrap());
        assert_eq!(fields(buf), Command::header(&base(), &joints).len());

        let mut d = Diagnostics::ZERO;
        d.n_tasks = 3;
        d.n_levels = 2;
        let c = d.columns(base());
        let mut buf = Vec::new();
        assert!(d.write(&c, &mut buf).unwrap());
        assert_eq!(fields(buf), Diagnostics::header(&c, &joints).len());
        // A later row with more tasks than the header has columns for is reported.
        d.n_tasks = 4;
        let mut buf = Vec::new();
        assert!(!d.write(&c, &mut buf).unwrap());
        assert_eq!(fields(buf), Diagnostics::header(&c, &joints).len());
    }
}
