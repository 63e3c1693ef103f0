//! Live behavior changes from `wbc ctl`, served beside the RT loop. A worker thread owns
//! the iceoryx2 ports of the behavior service: it turns each [`BehaviorCommand`] into a
//! [`Change`] (reading and checking behavior files there, never in the loop), hands it to
//! the loop through a bounded channel, and publishes the loop's verdict as a
//! [`BehaviorReply`]. The loop applies changes at a cycle boundary ([`Served::update`], or
//! `Law::idle` on its turns without a cycle: no driver, safe output) and hands replaced
//! behaviors back to the worker, which frees them.
//!
//! Goal, gain and enable changes allocate nothing in the loop; a move rebuilds the
//! hierarchy's workspace there (once, at the change).

// Over 600 lines: the worker that serves `wbc ctl` and the checks of every request kind, and their tests (160 lines).

use super::input;
use super::ipc::{self, Domain, Ipc, IpcError};
use super::signal::stop_requested;
use crate::control::behavior::BUILTIN;
use crate::control::law::{Law, LawError};
use crate::control::{Behavior, Change, SpecError, WholeBody};
use crate::model::{Data, Model};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use nalgebra::DVector;
use shm_types::{behavior, decode_name, BehaviorCommand, BehaviorReply, REPLY_TEXT_LEN};
use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Reply text, written without allocation.
struct Text {
    buf: [u8; REPLY_TEXT_LEN],
    len: usize,
}

impl Text {
    fn new() -> Self {
        Text {
            buf: [0; REPLY_TEXT_LEN],
            len: 0,
        }
    }
}

impl std::fmt::Write for Text {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        // Truncate at a character boundary; the last byte stays NUL.
        let room = REPLY_TEXT_LEN - 1 - self.len;
        let mut n = s.len().min(room);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

/// What the worker asks of the loop.
enum Request {
    Apply { seq: u64, change: Change },
    Show { seq: u64 },
}

/// What the loop answers.
struct Verdict {
    seq: u64,
    ok: bool,
    text: Text,
}

/// The loop's side: the law and the channels to the worker.
pub struct Served {
    pub law: WholeBody,
    requests: Receiver<Request>,
    verdicts: SyncSender<Verdict>,
    /// Applied changes go back to the worker, which frees them (and a replaced behavior).
    retired: SyncSender<Change>,
    stop: Arc<AtomicBool>,
    worker: Option<JoinHandle<()>>,
}

/// How many requests may wait for the next cycle boundary.
const QUEUE: usize = 8;
/// How often the worker looks for commands.
const POLL: Duration = Duration::from_millis(2);

impl Served {
    /// Serve `law` on `domain`'s behavior service; the worker gets its own copy of `model`
    /// to check behavior files against.
    pub fn start(domain: &Domain, model: &Model, law: WholeBody) -> Result<Served, IpcError> {
        let (req_tx, requests) = sync_channel(QUEUE);
        let (verdicts, verdict_rx) = sync_channel(QUEUE);
        let (retired, retired_rx) = sync_channel::<Change>(QUEUE);
        let stop = Arc::new(AtomicBool::new(false));
        // Ports are made in the worker (they are not Send); set-up errors come back here.
        let (ready_tx, ready_rx) = sync_channel::<Result<(), IpcError>>(1);
        let (domain, model, flag) = (domain.clone(), model.clone(), stop.clone());
        let worker = std::thread::Builder::new()
            .name("wbc-behavior".into())
            .spawn(move || {
                let ports = Ports::open(&domain);
                let ports = match ports {
                    Ok(p) => {
                        let _ = ready_tx.send(Ok(()));
                        p
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                serve(&ports, &model, &req_tx, &verdict_rx, &retired_rx, &flag);
            })
            .map_err(|e| IpcError::Transfer {
                what: "start the behavior worker",
                detail: e.to_string(),
            })?;
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(e),
            Err(_) => {
                return Err(IpcError::Transfer {
                    what: "start the behavior worker",
                    detail: "it ended before opening its ports".into(),
                })
            }
        }
        Ok(Served {
            law,
            requests,
            verdicts,
            retired,
            stop,
            worker: Some(worker),
        })
    }

    /// Apply what is waiting, at this cycle boundary.
    fn apply_pending(&mut self, model: &Model) {
        loop {
            let request = match self.requests.try_recv() {
                Ok(r) => r,
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return,
            };
            let mut text = Text::new();
            let (seq, ok) = match request {
                Request::Apply { seq, mut change } => {
                    let what = describe_change(&change);
                    let ok = match self.law.apply(model, &mut change) {
                        Ok(()) => {
                            let _ = write!(text, "applied: {what}");
                            true
                        }
                        Err(e) => {
                            let _ = write!(text, "refused ({what}): {e}");
                            false
                        }
                    };
                    // Freed by the worker, not here (the queue holds QUEUE; a full one,
                    // which the worker drains every 2 ms, frees it here instead).
                    let _ = self.retired.try_send(change);
                    (seq, ok)
                }
                Request::Show { seq } => {
                    let _ = describe(&self.law, model, &mut text);
                    (seq, true)
                }
            };
            let _ = self.verdicts.try_send(Verdict { seq, ok, text });
        }
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

impl Law for Served {
    fn update(
        &mut self,
        model: &Model,
        data: &mut Data,
        q: &DVector<f64>,
        v: &DVector<f64>,
        tau: &mut [f64],
    ) -> Result<(), LawError> {
        self.apply_pending(model);
        self.law.update(model, data, q, v, tau)
    }

    fn diagnostics(&mut self, out: &mut shm_types::Diagnostics) {
        self.law.diagnostics(out);
    }

    fn activate(&mut self, period: f64) {
        self.law.activate(period);
    }

    fn set_supports_lost(&mut self, lost: &[bool]) {
        self.law.set_supports_lost(lost);
    }

    /// No cycle ran: serve what is waiting now rather than leave `wbc ctl` unanswered while
    /// the loop is safe or has no driver.
    fn idle(&mut self, model: &Model) {
        self.apply_pending(model);
    }
}

fn describe_change(c: &Change) -> &'static str {
    match c {
        Change::Goal { .. } => "set goal",
        Change::Gains { .. } => "set gains",
        Change::Enable { enabled: true, .. } => "enable",
        Change::Enable { enabled: false, .. } => "disable",
        Change::Move { insert: false, .. } => "move to level",
        Change::Move { insert: true, .. } => "move to a new level",
        Change::Load(_) => "load behavior",
    }
}

/// The running hierarchy, one line per level and primitive, with this cycle's feasibility.
fn describe(law: &WholeBody, model: &Model, out: &mut Text) -> std::fmt::Result {
    let b = &law.behavior;
    let h = &b.hierarchy;
    // The period is the driver's, from its handshake (Law::activate).
    writeln!(
        out,
        "behavior '{}': {} levels, blend {} s ({} cycles at the period {} us), torque limits {}, {} cycles, {} changes",
        b.name,
        h.levels.len(),
        b.blend,
        (b.blend / law.period).round(),
        (law.period * 1e6).round(),
        if h.effort.is_empty() { "off" } else { "on" },
        law.cycles,
        law.changes
    )?;
    if let Some(s) = &h.support {
        write!(out, "supports:")?;
        for &f in &s.frames {
            write!(out, " {}", model.frames[f].name)?;
        }
        writeln!(out)?;
    }
    if let (Some(c), Some(s)) = (&h.contact, &h.support) {
        let r = &c.report;
        writeln!(
            out,
            "contact cones: mu {} min normal {} N CoP margin {} m; this cycle: {}",
            c.spec.mu,
            c.spec.min_normal,
            c.spec.cop_margin,
            if r.infeasible {
                "INFEASIBLE (least violation)"
            } else if r.scaled {
                "levels scaled"
            } else if r.internal {
                "internal forces"
            } else {
                "inside"
            }
        )?;
        for ((sole, &f), lost) in r.soles.iter().zip(&s.frames).zip(c.lost()) {
            let w = &sole.wrench;
            writeln!(
                out,
                "  {:<12} normal {:8.1} N  CoP {:+.1} mm inside the edge  friction {:.3}  \
                 wrench [{:.1} {:.1} {:.1} | {:.1} {:.1} {:.1}]{}",
                model.frames[f].name,
                sole.normal,
                1e3 * sole.cop_margin,
                sole.friction_ratio,
                w[0],
                w[1],
                w[2],
                w[3],
                w[4],
                w[5],
                if lost {
                    "  OUT OF CONTACT (held at zero)"
                } else {
                    ""
                }
            )?;
        }
    }
    let sat = &h.saturation;
    if sat.joints_over > 0 {
        write!(
            out,
            "torque limits: {} joints over their effort:",
            sat.joints_over
        )?;
        for (j, _) in sat.joint.iter().enumerate().filter(|(_, &over)| over) {
            write!(out, " {}", model.joint_names[j])?;
        }
        writeln!(
            out,
            "{}",
            if sat.clipped {
                " (top levels alone too strong: clipped)"
            } else {
                " (lower levels scaled)"
            }
        )?;
    }
    let mut errors = [0.0; shm_types::MAX_TASKS];
    let n = h.primitives.len().min(errors.len());
    law.task_errors(&mut errors[..n]);
    for (l, level) in h.levels.iter().enumerate() {
        let r = &h.reports[l];
        let state = if r.rows == 0 {
            "idle"
        } else if r.infeasible {
            "INFEASIBLE"
        } else {
            "feasible"
        };
        write!(
            out,
            "level {l}: rank {}/{} condition {:.3e} {state}",
            r.rank, r.rows, r.condition
        )?;
        let scale = match &h.contact {
            Some(c) => c.report.scale.get(l + 1),
            None => h.saturation.scale.get(l + 1),
        };
        match scale {
            Some(s) if *s < 1.0 => writeln!(out, ", motion scaled to {s:.3}")?,
            _ => writeln!(out)?,
        }
        for &p in level {
            let prim = &h.primitives[p];
            let g = prim.gains;
            write!(
                out,
                "  {:<12} {:<18} kp {} kv {} v_max {}",
                prim.name,
                kind_name(&prim.kind),
                g.kp,
                g.kv,
                g.v_max
            )?;
            if prim.a_max.is_finite() {
                write!(out, " a_max {}", prim.a_max)?;
            }
            if let Some(reach) = &prim.reach {
                let from = &model.frames[reach.from].name;
                write!(out, " reach {} from {from}", reach.radius)?;
            }
            writeln!(
                out,
                "{} error {:.4}",
                if prim.enabled { "" } else { " DISABLED" },
                errors.get(p).copied().unwrap_or(0.0)
            )?;
        }
    }
    Ok(())
}

fn kind_name(k: &crate::control::PrimitiveKind) -> &'static str {
    use crate::control::PrimitiveKind as K;
    match k {
        K::JointLimits { .. } => "joint_limits",
        K::Cog { .. } => "cog",
        K::FramePosition { .. } => "frame_position",
        K::FrameOrientation { .. } => "frame_orientation",
        K::Posture => "posture",
    }
}

/// The worker's ports.
struct Ports {
    commands: Subscriber<Ipc, BehaviorCommand, ()>,
    replies: Publisher<Ipc, BehaviorReply, ()>,
    _node: iceoryx2::node::Node<Ipc>,
}

impl Ports {
    fn open(domain: &Domain) -> Result<Ports, IpcError> {
        let node = domain.node("wbc-controller-behavior")?;
        let commands = ipc::subscriber(&node, shm_types::service::BEHAVIOR)?;
        let replies = ipc::publisher(&node, shm_types::service::BEHAVIOR_REPLY)?;
        Ok(Ports {
            commands,
            replies,
            _node: node,
        })
    }

    fn reply(&self, seq: u64, ok: bool, text: &[u8]) {
        let mut r = BehaviorReply::ZERO;
        r.seq = seq;
        r.ok = ok as u32;
        let n = text.len().min(REPLY_TEXT_LEN - 1);
        r.text[..n].copy_from_slice(&text[..n]);
        if let Ok(sample) = self.replies.loan_uninit() {
            let _ = sample.write_payload(r).send();
        }
    }
}

/// Why `hold` does not run on a floating base.
pub const HOLD_NEEDS_FIXED_BASE: &str = "the built-in 'hold' (joint limits | posture held \
    where it started) is for a fixed-base robot; a floating-base robot must name its \
    supports: run paper-eq31 (the default), paper-eq29, or a behavior file with \
    `supports = [...]`, or weld the base with --fixed-base";

/// A built-in behavior by name, or else a behavior file read with a size limit
/// ([`input::MAX_TEXT_FILE`]): only a regular file of at most that size is read, so
/// `load /dev/zero` or a FIFO is refused at once instead of filling the memory or blocking
/// the worker for good.
///
/// `hold` is for a fixed base; on a floating base it is refused with a line saying so.
pub fn load_behavior(model: &Model, name_or_path: &str) -> Result<Behavior, SpecError> {
    if name_or_path == "hold" && model.is_floating() {
        return Err(SpecError {
            origin: "hold".into(),
            line: 0,
            column: 0,
            message: HOLD_NEEDS_FIXED_BASE.into(),
        });
    }
    if let Some((name, text)) = BUILTIN.iter().find(|(name, _)| *name == name_or_path) {
        return Behavior::from_toml_str(model, text, name);
    }
    let text =
        input::read_text_file(Path::new(name_or_path), input::MAX_TEXT_FILE).map_err(|e| {
            SpecError {
                origin: name_or_path.to_string(),
                line: 0,
                column: 0,
                message: e.to_string(),
            }
        })?;
    Behavior::from_toml_str(model, &text, name_or_path)
}

/// Replies kept to answer a repeated command again instead of applying it twice.
const REMEMBERED: usize = 16;

/// The worker: commands in, changes to the loop, verdicts out, old behaviors freed.
fn serve(
    ports: &Ports,
    model: &Model,
    to_loop: &SyncSender<Request>,
    verdicts: &Receiver<Verdict>,
    retired: &Receiver<Change>,
    stop: &AtomicBool,
) {
    // (seq, ok, text) of the last answers, and the commands still waiting for the loop.
    let mut answered: std::collections::VecDeque<(u64, bool, Vec<u8>)> =
        std::collections::VecDeque::with_capacity(REMEMBERED);
    let mut waiting: Vec<u64> = Vec::new();
    while !stop.load(Ordering::Relaxed) && !stop_requested() {
        while let Ok(Some(sample)) = ports.commands.receive() {
            let cmd = *sample.payload();
            drop(sample);
            // A client re-sends until it hears back: answer repeats, never apply twice.
            if let Some((_, ok, text)) = answered.iter().find(|(s, _, _)| *s == cmd.seq) {
                ports.reply(cmd.seq, *ok, text);
                continue;
            }
            if waiting.contains(&cmd.seq) {
                continue;
            }
            match translate(model, &cmd) {
                Ok(request) => {
                    if to_loop.try_send(request).is_err() {
                        ports.reply(
                            cmd.seq,
                            false,
                            b"refused: the controller is busy (queue full)",
                        );
                    } else {
                        waiting.push(cmd.seq);
                    }
                }
                Err(message) => {
                    ports.reply(cmd.seq, false, message.as_bytes());
                    remember(&mut answered, cmd.seq, false, message.into_bytes());
                }
            }
        }
        while let Ok(v) = verdicts.try_recv() {
            let text = &v.text.buf[..v.text.len];
            ports.reply(v.seq, v.ok, text);
            waiting.retain(|&s| s != v.seq);
            remember(&mut answered, v.seq, v.ok, text.to_vec());
        }
        while retired.try_recv().is_ok() {}
        std::thread::sleep(POLL);
    }
}

fn remember(
    answered: &mut std::collections::VecDeque<(u64, bool, Vec<u8>)>,
    seq: u64,
    ok: bool,
    text: Vec<u8>,
) {
    if answered.len() == REMEMBERED {
        answered.pop_front();
    }
    answered.push_back((seq, ok, text));
}

/// A command as a change (or a show), checked as far as it can be without the loop.
fn translate(model: &Model, c: &BehaviorCommand) -> Result<Request, String> {
    let seq = c.seq;
    let name = || {
        decode_name(&c.primitive)
            .map(str::to_string)
            .map_err(|e| format!("refused: bad primitive name: {e}"))
    };
    let change = match c.kind {
        behavior::SET_GOAL => {
            let n = c.n_values as usize;
            if n > c.values.len() {
                return Err(format!(
                    "refused: {n} goal values (at most {})",
                    c.values.len()
                ));
            }
            Change::Goal {
                primitive: name()?,
                goal: c.values[..n].to_vec(),
            }
        }
        behavior::SET_GAINS => {
            let keep = |x: f64| (!x.is_nan()).then_some(x);
            Change::Gains {
                primitive: name()?,
                kp: keep(c.kp),
                kv: keep(c.kd),
                v_max: keep(c.v_max),
            }
        }
        behavior::ENABLE | behavior::DISABLE => Change::Enable {
            primitive: name()?,
            enabled: c.kind == behavior::ENABLE,
        },
        behavior::MOVE_TO_LEVEL | behavior::INSERT_LEVEL => Change::Move {
            primitive: name()?,
            level: c.level as usize,
            insert: c.kind == behavior::INSERT_LEVEL,
        },
        behavior::LOAD => {
            let path = decode_name(&c.path).map_err(|e| format!("refused: bad path: {e}"))?;
            let mut b = load_behavior(model, path).map_err(|e| format!("refused: {e}"))?;
            if b.torque_limits {
                // Here, not in the loop: it allocates.
                b.hierarchy.limit_to_efforts(model);
            }
            Change::Load(Box::new(b))
        }
        behavior::SHOW => return Ok(Request::Show { seq }),
        k => return Err(format!("refused: unknown command kind {k}")),
    };
    Ok(Request::Apply { seq, change })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{builtin, BaseKind};
    use shm_types::{encode_name, BEHAVIOR_PATH_LEN, MAX_BEHAVIOR_VALUES, PRIMITIVE_NAME_LEN};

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
        fn value(&mut self) -> f64 {
            const POOL: [f64; 12] = [
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                1e300,
                -1e300,
                f64::MAX,
                5e-324,
                0.0,
                -0.0,
                -1.0,
                1e9,
                1e6,
            ];
            match self.below(3) {
                0 => POOL[self.below(POOL.len())],
                1 => f64::from_bits(self.next()),
                _ => self.next() as f64 / u64::MAX as f64 * 2.0 - 0.5,
            }
        }
    }

    /// A behavior command as a rogue or careless client might send it.
    fn random_command(r: &mut Mix, seq: u64, names: &[String]) -> BehaviorCommand {
        let mut c = BehaviorCommand::ZERO;
        c.seq = seq;
        c.kind = if r.below(8) == 0 {
            r.next() as u32
        } else {
            r.below(9) as u32 + 1
        };
        c.level = [0, 1, 2, 3, 4, 5, r.next() as u32][r.below(7)];
        c.n_values = if r.below(6) == 0 {
            r.next() as u32
        } else {
            r.below(MAX_BEHAVIOR_VALUES + 1) as u32
        };
        for x in c.values.iter_mut() {
            *x = if r.below(2) == 0 { r.value() } else { 0.1 };
        }
        let gain = |r: &mut Mix| if r.below(3) == 0 { f64::NAN } else { r.value() };
        c.kp = gain(r);
        c.kd = gain(r);
        c.v_max = gain(r);
        match r.below(4) {
            0 => {
                for b in c.primitive.iter_mut() {
                    *b = r.next() as u8;
                }
            }
            1 => c.primitive = encode_name::<PRIMITIVE_NAME_LEN>("nonesuch").unwrap(),
            _ => {
                let name = &names[r.below(names.len())];
                c.primitive = encode_name(name).unwrap();
            }
        }
        let paths = [
            "paper-eq29",
            "paper-eq31",
            "hold",
            "/dev/zero",
            "/nonexistent",
            "",
        ];
        if r.below(5) == 0 {
            for b in c.path.iter_mut() {
                *b = r.next() as u8;
            }
        } else {
            c.path = encode_name::<BEHAVIOR_PATH_LEN>(paths[r.below(paths.len())]).unwrap();
        }
        c
    }

    /// Issue 20: random behavior commands, the wire's whole range. Each is refused with
    /// a line or turned into a change; the law accepts or refuses that change with a
    /// line; never a panic. After every accepted change the law's next cycles give
    /// finite torques within the efforts, or an error (the loop's safe output), never
    /// NaN.
    #[test]
    fn random_behavior_commands_are_refused_or_applied_cleanly() {
        let model = builtin::humanoid(BaseKind::Floating);
        let names = |law: &WholeBody| -> Vec<String> {
            law.hierarchy()
                .primitives
                .iter()
                .map(|p| p.name.clone())
                .collect()
        };
        let fresh = || WholeBody::new(&model, load_behavior(&model, "paper-eq31").unwrap(), 1e-3);
        let q = DVector::from_vec(builtin::humanoid_stance(&model));
        let v = DVector::zeros(model.nv);
        let mut data = Data::new(&model);
        let mut tau = vec![0.0; model.joint_names.len()];
        let effort: Vec<f64> = model.limits.iter().map(|l| l.effort).collect();
        let mut r = Mix(20);
        let mut law = fresh();
        let (mut refused, mut applied, mut rejected, mut failed) = (0, 0, 0, 0);
        for case in 0..3000u64 {
            if case % 40 == 0 {
                law = fresh();
            }
            let c = random_command(&mut r, case, &names(&law));
            match translate(&model, &c) {
                Err(line) => {
                    refused += 1;
                    assert!(line.starts_with("refused: ") && line.len() > 9, "{line}");
                }
                Ok(Request::Show { seq }) => {
                    assert_eq!(seq, case);
                    let mut text = Text::new();
                    describe(&law, &model, &mut text).unwrap();
                    assert!(text.len > 0);
                }
                Ok(Request::Apply { seq, mut change }) => {
                    assert_eq!(seq, case);
                    match law.apply(&model, &mut change) {
                        Ok(()) => applied += 1,
                        Err(e) => {
                            rejected += 1;
                            assert!(!e.to_string().is_empty());
                        }
                    }
                }
            }
            for _ in 0..2 {
                match law.update(&model, &mut data, &q, &v, &mut tau) {
                    Ok(()) => {
                        for (j, (t, e)) in tau.iter().zip(&effort).enumerate() {
                            assert!(t.is_finite(), "case {case}: tau[{j}] = {t}: {c:?}");
                            if law.behavior.torque_limits {
                                assert!(t.abs() <= *e, "case {case}: tau[{j}] = {t}");
                            }
                        }
                    }
                    Err(_) => failed += 1,
                }
            }
        }
        println!("{refused} refused by the worker, {applied} applied, {rejected} refused by the law, {failed} cycles failed");
        assert!(refused > 0 && applied > 0 && rejected > 0);
    }
}
