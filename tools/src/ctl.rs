//! `wbc ctl`: talk to a running `wbc-controller` (by `--domain`): change a primitive's goal
//! or gains, enable or disable it, move it to another level, load a behavior, or show the
//! hierarchy with each level's feasibility. The controller checks every request and answers;
//! a refused one leaves the loop untouched and is one error line here.

use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, Subcommand};
use controller::rt::ipc::{self, Domain, Ipc};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use shm_types::{behavior, decode_name, encode_name, service, BehaviorCommand, BehaviorReply};
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct CtlArgs {
    /// The controller's iceoryx2 domain (as given to wbc-controller --domain).
    #[arg(long, default_value = "default")]
    domain: String,
    /// How long to wait for the controller's answer.
    #[arg(long, default_value = "2s", value_parser = parse_duration)]
    timeout: Duration,
    #[command(subcommand)]
    request: Request,
}

#[derive(Subcommand)]
enum Request {
    /// Print the running hierarchy: levels top first, each level's rank, condition and
    /// feasibility, each primitive's gains and current error.
    Show,
    /// Set a primitive's goal: a point X,Y,Z (m), X,Y for a horizontal COG, or one value per
    /// joint for a posture.
    SetGoal {
        primitive: String,
        #[arg(value_delimiter = ',', allow_hyphen_values = true, required = true)]
        values: Vec<f64>,
    },
    /// Set a primitive's gains; omitted ones keep their value.
    SetGains {
        primitive: String,
        /// Proportional gain (1/s²).
        #[arg(long, allow_hyphen_values = true)]
        kp: Option<f64>,
        /// Derivative gain (1/s).
        #[arg(long, allow_hyphen_values = true)]
        kv: Option<f64>,
        /// Saturation of the desired velocity (units of the primitive per second).
        #[arg(long, allow_hyphen_values = true)]
        v_max: Option<f64>,
    },
    /// Enable a primitive.
    Enable { primitive: String },
    /// Disable a primitive (its rows leave the hierarchy; the torque blends).
    Disable { primitive: String },
    /// Move a primitive to level LEVEL (0 = top), sharing it; with --new-level, into a new
    /// level inserted there.
    Move {
        primitive: String,
        level: u32,
        /// Insert a new level at LEVEL instead of joining the existing one.
        #[arg(long)]
        new_level: bool,
    },
    /// Run another behavior: a built-in name (paper-eq29, paper-eq31) or a TOML file,
    /// read by the controller (give a path it can read).
    Load { behavior: String },
}

fn parse_duration(s: &str) -> Result<Duration, String> {
    let (num, scale) = if let Some(x) = s.strip_suffix("ms") {
        (x, 1e-3)
    } else if let Some(x) = s.strip_suffix('s') {
        (x, 1.0)
    } else {
        (s, 1.0)
    };
    let v: f64 = num
        .parse()
        .map_err(|_| format!("'{s}' is not a duration like 2s or 500ms"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("'{s}' must be positive"));
    }
    Duration::try_from_secs_f64(v * scale).map_err(|e| format!("'{s}': {e}"))
}

/// Build the wire command for `request`.
fn command(request: &Request, seq: u64) -> Result<BehaviorCommand> {
    let mut c = BehaviorCommand::ZERO;
    c.seq = seq;
    c.kp = f64::NAN;
    c.kd = f64::NAN;
    c.v_max = f64::NAN;
    let name = |c: &mut BehaviorCommand, p: &str| -> Result<()> {
        c.primitive = encode_name(p).map_err(|e| anyhow!("primitive name: {e}"))?;
        Ok(())
    };
    match request {
        Request::Show => c.kind = behavior::SHOW,
        Request::SetGoal { primitive, values } => {
            c.kind = behavior::SET_GOAL;
            name(&mut c, primitive)?;
            if values.len() > c.values.len() {
                bail!(
                    "at most {} goal values, got {}",
                    c.values.len(),
                    values.len()
                );
            }
            if let Some(x) = values.iter().find(|x| !x.is_finite()) {
                bail!("goal value {x} is not a finite number");
            }
            c.values[..values.len()].copy_from_slice(values);
            c.n_values = values.len() as u32;
        }
        Request::SetGains {
            primitive,
            kp,
            kv,
            v_max,
        } => {
            c.kind = behavior::SET_GAINS;
            name(&mut c, primitive)?;
            if kp.is_none() && kv.is_none() && v_max.is_none() {
                bail!("give at least one of --kp, --kv, --v-max");
            }
            c.kp = kp.unwrap_or(f64::NAN);
            c.kd = kv.unwrap_or(f64::NAN);
            c.v_max = v_max.unwrap_or(f64::NAN);
        }
        Request::Enable { primitive } => {
            c.kind = behavior::ENABLE;
            name(&mut c, primitive)?;
        }
        Request::Disable { primitive } => {
            c.kind = behavior::DISABLE;
            name(&mut c, primitive)?;
        }
        Request::Move {
            primitive,
            level,
            new_level,
        } => {
            c.kind = if *new_level {
                behavior::INSERT_LEVEL
            } else {
                behavior::MOVE_TO_LEVEL
            };
            name(&mut c, primitive)?;
            c.level = *level;
        }
        Request::Load { behavior: b } => {
            c.kind = behavior::LOAD;
            // A relative path means the same file to the controller as to us.
            let path = if std::path::Path::new(b).exists() {
                std::fs::canonicalize(b)
                    .with_context(|| format!("cannot resolve {b}"))?
                    .display()
                    .to_string()
            } else {
                b.clone()
            };
            c.path = encode_name(&path).map_err(|e| anyhow!("behavior path: {e}"))?;
        }
    }
    Ok(c)
}

/// A connection to a controller's behavior service.
pub struct Client {
    domain: String,
    tx: Publisher<Ipc, BehaviorCommand, ()>,
    rx: Subscriber<Ipc, BehaviorReply, ()>,
    _node: iceoryx2::node::Node<Ipc>,
}

impl Client {
    pub fn new(domain: &str) -> Result<Client> {
        ipc::init_logging();
        let d = Domain::new(domain)?;
        let node = d.node(&format!("wbc-ctl-{}", std::process::id()))?;
        Ok(Client {
            domain: domain.to_string(),
            tx: ipc::publisher(&node, service::BEHAVIOR)?,
            rx: ipc::subscriber(&node, service::BEHAVIOR_REPLY)?,
            _node: node,
        })
    }

    /// Send one request and wait for the answer; `Ok(text)` when applied.
    pub fn request(&self, req: &RequestSpec, timeout: Duration) -> Result<String> {
        let seq = ipc::new_session();
        let cmd = command(&req.0, seq)?;
        let start = Instant::now();
        let mut last_send: Option<Instant> = None;
        loop {
            // Re-send until answered: a repeat is answered, never applied twice.
            if last_send.is_none_or(|t| t.elapsed() > Duration::from_millis(100)) {
                let sample = self
                    .tx
                    .loan_uninit()
                    .map_err(|e| anyhow!("cannot send the request: {e:?}"))?;
                sample
                    .write_payload(cmd)
                    .send()
                    .map_err(|e| anyhow!("cannot send the request: {e:?}"))?;
                last_send = Some(Instant::now());
            }
            while let Some(sample) = self
                .rx
                .receive()
                .map_err(|e| anyhow!("cannot read the answer: {e:?}"))?
            {
                let reply = sample.payload();
                if reply.seq != seq {
                    continue;
                }
                let text = decode_name(&reply.text)
                    .unwrap_or("(the answer is not UTF-8)")
                    .trim_end()
                    .to_string();
                return if reply.ok == 1 {
                    Ok(text)
                } else {
                    Err(anyhow!("{text}"))
                };
            }
            if start.elapsed() > timeout {
                bail!(
                    "no answer from a controller in domain '{}' within {:?} (is wbc-controller \
                     running there with a behavior?)",
                    self.domain,
                    timeout
                );
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// A parsed request.
pub struct RequestSpec(Request);

impl RequestSpec {
    /// Set a primitive's goal.
    pub fn set_goal(primitive: &str, values: &[f64]) -> Self {
        RequestSpec(Request::SetGoal {
            primitive: primitive.to_string(),
            values: values.to_vec(),
        })
    }
}

pub fn run(args: CtlArgs) -> Result<()> {
    let text = Client::new(&args.domain)?.request(&RequestSpec(args.request), args.timeout)?;
    println!("{text}");
    Ok(())
}
