//! The per-cycle decisions, free of iceoryx2: which command answers the state, and what
//! to apply when none does (hold the last good torque a few cycles, then damp).

use crate::counters::Counters;
use crate::hardware::Hardware;
use shm_types::{mode, status, Command, InvalidMessage, State, MAX_DOF};

/// What a received command is to the current state.
#[derive(Debug, Clone, PartialEq)]
pub enum Intake {
    /// From a session other than the accepted controller's (or none is accepted).
    Foreign,
    /// Ours, but its seq or state stamp is not the current state's.
    Stale,
    /// Ours and answering, but `Command::validate` refuses it (NaN torque, wrong dof).
    Invalid(InvalidMessage),
    /// `Command[k]` for `State[k]`: use it.
    Answer,
}

/// Classifies `c` against the state just published and the accepted controller session.
pub fn classify(c: &Command, state: &State, controller: Option<u64>) -> Intake {
    if Some(c.session) != controller {
        Intake::Foreign
    } else if c.seq != state.seq || c.state_stamp_ns != state.stamp_ns {
        Intake::Stale
    } else if let Err(e) = c.validate(state.dof) {
        Intake::Invalid(e)
    } else {
        Intake::Answer
    }
}

/// Where a cycle's torque came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// The command's torque (after [`Hardware::limit`]).
    Command,
    /// The last good torque, after a miss.
    Hold,
    /// The hardware's safe damping.
    Damp,
}

impl Output {
    /// The `State::status` bit that reports it (0 for a command).
    pub fn status(self) -> u32 {
        match self {
            Output::Command => 0,
            Output::Hold => status::HOLDING,
            Output::Damp => status::DAMPING,
        }
    }
}

/// Hold-then-damp: the torque of each cycle from what arrived, with the last good one kept.
#[derive(Debug, Clone)]
pub struct Fallback {
    who: &'static str,
    hold_cycles: u64,
    dof: usize,
    tau: [f64; MAX_DOF],
    last_good: [f64; MAX_DOF],
}

impl Fallback {
    /// For `dof` joints (at most `MAX_DOF`), holding `hold_cycles` cycles after a miss;
    /// `who` prefixes its lines.
    pub fn new(who: &'static str, dof: usize, hold_cycles: u32) -> Self {
        Fallback {
            who,
            hold_cycles: u64::from(hold_cycles),
            dof: dof.min(MAX_DOF),
            tau: [0.0; MAX_DOF],
            last_good: [0.0; MAX_DOF],
        }
    }

    /// The torque chosen by the last [`Fallback::choose`].
    pub fn tau(&self) -> &[f64] {
        &self.tau[..self.dof]
    }

    /// Chooses cycle `seq`'s torque: `cmd` is the command that answered it (None: none
    /// did in time); `owed` says whether one was due (realtime, a controller accepted),
    /// which makes its absence a miss.
    pub fn choose<H: Hardware>(
        &mut self,
        seq: u64,
        cmd: Option<&Command>,
        owed: bool,
        hw: &mut H,
        n: &mut Counters,
    ) -> Output {
        let tau = &mut self.tau[..self.dof];
        let output = match cmd {
            Some(c) if c.mode == mode::NORMAL => {
                if n.consecutive_misses > 0 {
                    eprintln!(
                        "{}: commands back at state seq {seq} after {} missed",
                        self.who, n.consecutive_misses
                    );
                }
                n.consecutive_misses = 0;
                tau.copy_from_slice(&c.tau[..self.dof]);
                hw.limit(seq, tau);
                self.last_good[..self.dof].copy_from_slice(tau);
                Output::Command
            }
            Some(_) => {
                n.consecutive_misses = 0;
                Output::Damp
            }
            None if owed => {
                n.misses += 1;
                n.consecutive_misses += 1;
                if n.consecutive_misses == 1 {
                    eprintln!(
                        "{}: deadline miss at state seq {seq}: holding the last torque",
                        self.who
                    );
                }
                if n.consecutive_misses <= self.hold_cycles {
                    tau.copy_from_slice(&self.last_good[..self.dof]);
                    Output::Hold
                } else {
                    if n.consecutive_misses == self.hold_cycles + 1 {
                        eprintln!(
                            "{}: fallback: safe damping after {} held cycles",
                            self.who, self.hold_cycles
                        );
                    }
                    Output::Damp
                }
            }
            None => {
                n.no_controller += 1;
                Output::Damp
            }
        };
        if output == Output::Damp {
            hw.damp(tau);
        }
        output
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two joints whose damping is −kd·q̇ with q̇ = (1, −2), kd = 2; limit ±10.
    struct Joints;

    impl Hardware for Joints {
        type Error = String;
        fn read(&mut self, _: u64, _: &mut State) -> Result<(), String> {
            Ok(())
        }
        fn write(&mut self, _: u64, _: &[f64], o: Output) -> Result<Output, String> {
            Ok(o)
        }
        fn damp(&mut self, tau: &mut [f64]) {
            tau.copy_from_slice(&[-2.0, 4.0]);
        }
        fn limit(&mut self, _: u64, tau: &mut [f64]) {
            tau.iter_mut().for_each(|t| *t = t.clamp(-10.0, 10.0));
        }
    }

    const SESSION: u64 = 7;

    fn state(seq: u64) -> State {
        State {
            seq,
            stamp_ns: 1000 + seq,
            dof: 2,
            ..State::ZERO
        }
    }

    fn command(s: &State, tau: [f64; 2]) -> Command {
        let mut c = Command {
            seq: s.seq,
            session: SESSION,
            state_stamp_ns: s.stamp_ns,
            dof: 2,
            mode: mode::NORMAL,
            ..Command::ZERO
        };
        c.tau[..2].copy_from_slice(&tau);
        c
    }

    #[test]
    fn holds_the_last_good_torque_n_cycles_then_damps() {
        let (mut f, mut n, mut hw) = (Fallback::new("test", 2, 3), Counters::new(1, 1), Joints);
        let good = command(&state(0), [1.0, 50.0]);
        assert_eq!(
            f.choose(0, Some(&good), true, &mut hw, &mut n),
            Output::Command
        );
        assert_eq!(
            f.tau(),
            [1.0, 10.0],
            "limited before it is applied and kept"
        );
        for k in 1..=3 {
            assert_eq!(f.choose(k, None, true, &mut hw, &mut n), Output::Hold);
            assert_eq!(f.tau(), [1.0, 10.0]);
        }
        for k in 4..=6 {
            assert_eq!(f.choose(k, None, true, &mut hw, &mut n), Output::Damp);
            assert_eq!(f.tau(), [-2.0, 4.0]);
        }
        assert_eq!((n.misses, n.consecutive_misses), (6, 6));
        let back = command(&state(7), [3.0, 4.0]);
        assert_eq!(
            f.choose(7, Some(&back), true, &mut hw, &mut n),
            Output::Command
        );
        assert_eq!((f.tau(), n.consecutive_misses), (&[3.0, 4.0][..], 0));
        // A SAFE command is no miss: the hardware damps.
        let safe = Command {
            mode: mode::SAFE,
            ..back
        };
        assert_eq!(
            f.choose(8, Some(&safe), true, &mut hw, &mut n),
            Output::Damp
        );
        assert_eq!(n.misses, 6);
        // Nobody owed an answer: damping, counted apart.
        assert_eq!(f.choose(9, None, false, &mut hw, &mut n), Output::Damp);
        assert_eq!((n.misses, n.no_controller), (6, 1));
    }

    #[test]
    fn only_command_k_of_the_accepted_session_answers_state_k() {
        let s = state(5);
        let c = command(&s, [1.0, 2.0]);
        assert_eq!(classify(&c, &s, Some(SESSION)), Intake::Answer);
        assert_eq!(classify(&c, &s, None), Intake::Foreign);
        assert_eq!(classify(&c, &s, Some(SESSION + 1)), Intake::Foreign);
        let wrong_seq = Command { seq: 4, ..c };
        assert_eq!(classify(&wrong_seq, &s, Some(SESSION)), Intake::Stale);
        let wrong_stamp = Command {
            state_stamp_ns: 1,
            ..c
        };
        assert_eq!(classify(&wrong_stamp, &s, Some(SESSION)), Intake::Stale);
        let wrong_dof = Command { dof: 3, ..c };
        assert!(matches!(
            classify(&wrong_dof, &s, Some(SESSION)),
            Intake::Invalid(_)
        ));
    }

    #[test]
    fn nan_torques_are_invalid_and_the_cycle_falls_back() {
        let s = state(1);
        let (mut f, mut n, mut hw) = (Fallback::new("test", 2, 1), Counters::new(1, 1), Joints);
        let good = command(&state(0), [1.0, 2.0]);
        f.choose(0, Some(&good), true, &mut hw, &mut n);
        for k in 1..=2 {
            let s = state(k);
            let nan = command(&s, [f64::NAN, 0.0]);
            let intake = classify(&nan, &s, Some(SESSION));
            assert!(matches!(intake, Intake::Invalid(_)), "{intake:?}");
        }
        // Invalid commands are not used: hold once, then damp.
        assert_eq!(f.choose(s.seq, None, true, &mut hw, &mut n), Output::Hold);
        assert_eq!(f.tau(), [1.0, 2.0]);
        assert_eq!(f.choose(2, None, true, &mut hw, &mut n), Output::Damp);
        assert_eq!(f.tau(), [-2.0, 4.0]);
    }
}
