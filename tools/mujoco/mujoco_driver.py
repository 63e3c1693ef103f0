"""MuJoCo as the plant: a lockstep driver for `wbc-controller` over the wire contract.

An independent physics engine (MuJoCo's soft contacts, its own integrator and URDF import)
on the other side of the same iceoryx2 services as `wbc-plant` — the controller is the
unchanged binary. The robot is the repository's humanoid24 URDF with a free base, a plane,
and contact at the four corners of each sole (small spheres at the URDF's corner frames,
friction 0.7, as docs/bench/mujoco_step.py). The driver speaks shm-types' protocol in
Python (ctypes layouts with the contract's type names): handshake, State → wake event →
Command of the same seq and session → one 1 ms mj_step with that torque.

    python3 -m venv venv && venv/bin/pip install mujoco iceoryx2==0.10.0
    cargo build --release
    venv/bin/python tools/mujoco/mujoco_driver.py [--goal X Y Z] [--seconds S] [--out F.json]
    venv/bin/python tools/mujoco/mujoco_driver.py --tour 1.0 --goal X Y Z --goal ... [--out F.json]

It starts `wbc-controller` (in a private domain, the behavior paper-eq31 or --behavior) and
prints, and writes as JSON: whether the robot fell (base below 0.6 m or a sole tilted past
0.5 rad), the right hand's final distance to its goal, the largest COG error over the feet
centre, the soles' slip, and the largest one-cycle torque step after the first 50 ms.
With --tour, one run per hierarchy through every goal in turn, the goal changed live every
TOUR seconds with `wbc ctl set-goal` (as `wbc scenario reach --tour`).
"""

import argparse
import ctypes
import json
import os
import random
import re
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

import iceoryx2 as iox
import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..", "..")
URDF = os.path.join(ROOT, "controller", "robots", "humanoid24.urdf")
BEHAVIORS = os.path.join(ROOT, "controller", "behaviors")

# The wire contract (shm-types/src/lib.rs, version 1).
PROTOCOL_VERSION = 1
MAX_DOF, JOINT_NAME_LEN, ROBOT_NAME_LEN, MAX_FEET = 64, 32, 64, 2
ROLE_DRIVER = 1
FLOATING_BASE, LOCKSTEP = 1, 2
IN_CONTACT = 1
STATUS_SIMULATED, STATUS_SHUTTING_DOWN, STATUS_DAMPING = 1 << 3, 1 << 2, 1 << 1
MODE_NORMAL = 0
WAKE_DEADLINE_MS = 50
SAFE_DAMPING = 5.0  # N·m·s/rad, the torque of a SAFE command
F64, U32, U64, U8 = ctypes.c_double, ctypes.c_uint32, ctypes.c_uint64, ctypes.c_uint8


class FootContact(ctypes.Structure):
    _fields_ = [("wrench", F64 * 6), ("flags", U32), ("_reserved", U32)]

    @staticmethod
    def type_name():
        return "wbc::FootContact/v1"


class State(ctypes.Structure):
    _fields_ = [
        ("seq", U64), ("session", U64), ("stamp_ns", U64), ("time", F64),
        ("dof", U32), ("status", U32), ("hard_limit_contacts", U32), ("_reserved", U32),
        ("hard_limit_events", U64), ("missed_commands", U64),
        ("base_pose", F64 * 7), ("base_twist", F64 * 6),
        ("q", F64 * MAX_DOF), ("v", F64 * MAX_DOF), ("tau_applied", F64 * MAX_DOF),
        ("feet", FootContact * MAX_FEET),
    ]

    @staticmethod
    def type_name():
        return "wbc::State/v1"


class Command(ctypes.Structure):
    _fields_ = [
        ("seq", U64), ("session", U64), ("state_stamp_ns", U64), ("state_received_ns", U64),
        ("stamp_ns", U64), ("dof", U32), ("mode", U32), ("tau", F64 * MAX_DOF),
    ]

    @staticmethod
    def type_name():
        return "wbc::Command/v1"


class Handshake(ctypes.Structure):
    _fields_ = [
        ("protocol_version", U32), ("role", U32), ("dof", U32), ("flags", U32),
        ("period_ns", U64), ("session", U64), ("joint_names_hash", U64),
        ("robot_name", U8 * ROBOT_NAME_LEN), ("joint_names", (U8 * JOINT_NAME_LEN) * MAX_DOF),
    ]

    @staticmethod
    def type_name():
        return "wbc::Handshake/v1"


def joint_names_hash(fields):
    """64-bit FNV-1a over the NUL-padded name fields (shm_types::joint_names_hash)."""
    h = 0xCBF29CE484222325
    for field in fields:
        for b in field:
            h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def handshake(robot, joints, period_ns):
    h = Handshake()
    h.protocol_version, h.role, h.dof = PROTOCOL_VERSION, ROLE_DRIVER, len(joints)
    h.flags, h.period_ns = FLOATING_BASE | LOCKSTEP, period_ns
    h.session = random.getrandbits(64)
    h.robot_name[: len(robot)] = robot.encode()
    fields = []
    for i, name in enumerate(joints):
        b = name.encode().ljust(JOINT_NAME_LEN, b"\0")
        h.joint_names[i][:] = b
        fields.append(b)
    h.joint_names_hash = joint_names_hash(fields)
    return h


# The robot: the URDF with a free base, a plane and sphere corners (docs/bench/mujoco_step.py).
RADIUS = 0.002


def fixed_frames():
    """Fixed-joint frames of the URDF: name → (parent link, xyz)."""
    out = {}
    for j in ET.parse(URDF).getroot().iter("joint"):
        if j.get("type") == "fixed":
            child = j.find("child").get("link")
            origin = j.find("origin")
            if any(float(x) != 0 for x in origin.get("rpy", "0 0 0").split()):
                sys.exit(f"fixed joint {j.get('name')}: rotated frames are not handled")
            xyz = [float(x) for x in origin.get("xyz").split()]
            out[child] = (j.find("parent").get("link"), np.array(xyz))
    return out


def frame_on_body(m, frames, name):
    """(MuJoCo body, offset) of a URDF frame; MuJoCo merges fixed children into parents."""
    offset = np.zeros(3)
    while mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name) < 0:
        name, xyz = frames[name]
        offset = offset + xyz
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name), offset


def build(frames):
    spec = mujoco.MjSpec.from_file(URDF)
    spec.option.timestep = 1e-3
    spec.worldbody.first_body().add_freejoint()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    for side in ("l", "r"):
        for corner in ("fl", "fr", "bl", "br"):
            parent, xyz = frames[f"{side}_sole_{corner}"]
            spec.body(parent).add_geom(
                name=f"{side}_{corner}",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[RADIUS, 0, 0],
                pos=xyz + [0, 0, RADIUS],
                friction=[0.7, 0.005, 0.0001],
            )
    return spec.compile()


def frame_pos(m, d, frames, name):
    b, xyz = frame_on_body(m, frames, name)
    return d.xpos[b] + d.xmat[b].reshape(3, 3) @ xyz


def sole_yaw(m, d, frames, name):
    """The heading of a sole's body x axis on the floor (rad)."""
    b, _ = frame_on_body(m, frames, name)
    r = d.xmat[b].reshape(3, 3)
    return float(np.arctan2(r[1, 0], r[0, 0]))


def qadr_of(m, name):
    return m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]


def stance(m, d, joints, frames):
    """The built-in stance (knees 0.4, elbows 0.3, hips and ankles pitched so the soles stay
    flat), the soles on the floor; the controller brings the COG over the feet."""
    pose = {"knee": 0.4, "elbow": 0.3, "hip_pitch": 0.2, "ankle_pitch": 0.2}
    for name in joints:
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        d.qpos[m.jnt_qposadr[j]] = next((v for k, v in pose.items() if name.endswith(k)), 0.0)
    # Lean δ (hips 0.2 + δ, ankles 0.2 − δ) so that the COM lies over the soles' centre.
    hips = [qadr_of(m, n) for n in joints if n.endswith("hip_pitch")]
    ankles = [qadr_of(m, n) for n in joints if n.endswith("ankle_pitch")]

    def offset(delta):
        d.qpos[hips], d.qpos[ankles] = 0.2 + delta, 0.2 - delta
        mujoco.mj_forward(m, d)
        soles = [frame_pos(m, d, frames, f) for f in ("l_sole", "r_sole")]
        return d.subtree_com[1][0] - 0.5 * (soles[0][0] + soles[1][0])

    delta = 0.0
    for _ in range(20):
        e = offset(delta)
        slope = (offset(delta + 1e-6) - e) / 1e-6
        if abs(e) < 1e-12 or slope == 0:
            break
        delta -= e / slope
    offset(delta)
    corners = [i for i in range(m.ngeom) if m.geom_type[i] == mujoco.mjtGeom.mjGEOM_SPHERE]
    d.qpos[2] -= min(d.geom_xpos[i][2] for i in corners) - RADIUS
    mujoco.mj_forward(m, d)
    # Lowered onto the floor: 0.3 s with the joints servoed at the stance, so that the soft
    # contacts bear the weight when the controller takes over (as a robot is set down).
    adr = [(qadr_of(m, n), m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in joints]
    hold = {a: d.qpos[a] for a, _ in adr}
    for _ in range(300):
        d.qfrc_applied[:] = 0
        for a, v in adr:
            d.qfrc_applied[v] = d.qfrc_bias[v] + 200.0 * (hold[a] - d.qpos[a]) - 5.0 * d.qvel[v]
        mujoco.mj_step(m, d)
    d.time = 0.0


class Link:
    """The driver's side of the services (shm-types' names and QoS)."""

    def __init__(self, domain):
        cfg = iox.config.default()
        cfg.global_cfg.prefix = iox.FileName.new(f"wbc_{domain}_")
        self.node = iox.NodeBuilder.new().config(cfg).create(iox.ServiceType.Ipc)

        def pubsub(name, t, history=0):
            return (
                self.node.service_builder(iox.ServiceName.new(name))
                .publish_subscribe(t)
                .max_publishers(4).max_subscribers(8).max_nodes(16)
                .subscriber_max_buffer_size(4).history_size(history)
                .enable_safe_overflow(True)
                .open_or_create()
            )

        def event(name):
            return (
                self.node.service_builder(iox.ServiceName.new(name))
                .event().max_notifiers(8).max_listeners(8).max_nodes(16)
                .deadline(iox.Duration.from_millis(WAKE_DEADLINE_MS))
                .open_or_create()
            )

        self.state = pubsub("wbc/state", State).publisher_builder().create()
        self.command = pubsub("wbc/command", Command).subscriber_builder().create()
        self.hs_out = pubsub("wbc/handshake/driver", Handshake, 1).publisher_builder().create()
        self.hs_in = pubsub("wbc/handshake/controller", Handshake, 1).subscriber_builder().create()
        self.wake_out = event("wbc/state/wake").notifier_builder().create()
        self.wake_in = event("wbc/command/wake").listener_builder().create()

    def send(self, state):
        self.state.send_copy(state)
        try:
            self.wake_out.notify()
        except iox.NotifierNotifyError:
            pass  # delivered, but later than the deadline after the previous one (Python)


def contacts(m, d, frames, feet_bodies):
    """Each foot's ground wrench (force, moment about its sole frame, world axes), flags."""
    feet = [FootContact(), FootContact()]
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        for k, body in enumerate(feet_bodies):
            g = c.geom1 if m.geom_bodyid[c.geom1] == body else c.geom2
            if m.geom_bodyid[g] != body:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            frame = c.frame.reshape(3, 3)
            force = frame.T @ f6[:3]  # on geom2, world axes
            if g == c.geom1:
                force = -force
            if force @ np.array([0, 0, 1.0]) <= 0:
                continue
            sole = frame_pos(m, d, frames, ("l_sole", "r_sole")[k])
            w = feet[k].wrench
            for a in range(3):
                w[a] += force[a]
            moment = np.cross(c.pos - sole, force)
            for a in range(3):
                w[3 + a] += moment[a]
            feet[k].flags = IN_CONTACT
    return feet


# `wbc scenario reach`'s targets (tools/src/scenario.rs, REACH_TARGETS), m, world.
REACH = [
    ("front", (0.35, -0.2, 0.9)), ("front_far", (1.0, -0.2, 0.9)), ("high", (0.2, -0.2, 1.5)),
    ("high_far", (0.3, -0.3, 2.3)), ("low_front", (0.55, -0.25, 0.25)), ("floor", (0.3, -0.2, 0.0)),
    ("lateral", (0.0, -0.6, 0.9)), ("lateral_far", (0.0, -1.3, 0.9)),
    ("low_lateral", (0.0, -0.6, 0.2)), ("behind", (-0.4, -0.2, 0.9)),
    ("behind_far", (-1.0, -0.3, 0.8)), ("behind_high", (-0.3, -0.1, 1.5)),
    ("across", (0.3, 0.3, 0.9)), ("across_far", (0.2, 0.9, 0.6)),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--goal", nargs=3, type=float, action="append",
                    help="right-hand goal (m, world); repeated: each goal, both hierarchies, as --reach")
    ap.add_argument("--behavior", default="paper_eq31", help="file in controller/behaviors")
    ap.add_argument("--seconds", type=float, default=4.0, help="simulated time of one run (s)")
    ap.add_argument("--reach", action="store_true",
                    help="every target of `wbc scenario reach`, both paper hierarchies, 3 s each")
    ap.add_argument("--targets", help="with --reach: only these target names, comma-separated")
    ap.add_argument("--controller", default=os.path.join(ROOT, "target", "release", "wbc-controller"),
                    help="the controller binary (its directory's `wbc` records with --record)")
    ap.add_argument("--tour", type=float, metavar="SECONDS",
                    help="with --goal: one run per hierarchy through every goal in turn, the hand's "
                         "goal changed live every SECONDS (`wbc ctl set-goal`), --seconds after the last")
    ap.add_argument("--out", help="write the summary here (JSON)")
    ap.add_argument("--record", metavar="DIR",
                    help="also record the loop with `wbc record` (state, command, diagnostics CSV)")
    a = ap.parse_args()
    goals = [(f"goal{i}", g) for i, g in enumerate(a.goal or [])]
    if a.tour is not None:
        if not goals or a.tour <= 0:
            sys.exit("--tour needs a positive period and at least one --goal")
        runs = []
        tour = [g for _, g in goals]
        for behavior in ("paper_eq29", "paper_eq31"):
            seconds = a.tour * (len(tour) - 1) + a.seconds
            record = a.record and os.path.join(a.record, behavior)
            r = run(behavior, tour[0], seconds, a.controller, record, tour=(a.tour, tour))
            r["target_name"] = "tour"
            runs.append(r)
            print(f"tour {behavior:10} fell {str(r['fell']):5} at {r['fell_at_s'] or 0:6.2f} s "
                  f"slip {1e3 * r['max_slip_m']:5.1f} mm turn {r['max_sole_turn_rad']:.3f} rad "
                  f"step {r['max_torque_step_nm']:6.2f} N·m ({r['max_torque_step_joint']} "
                  f"@{r['max_torque_step_at_s']:.3f} s)", flush=True)
    elif not a.reach and len(goals) <= 1:
        summary = run(a.behavior, goals[0][1] if goals else None, a.seconds, a.controller, a.record)
        print(json.dumps(summary, indent=1))
        runs = summary
    else:
        runs = []
        for name, goal in goals if len(goals) > 1 else REACH:
            if a.targets and name not in a.targets.split(","):
                continue
            for behavior in ("paper_eq29", "paper_eq31"):
                r = run(behavior, goal, 3.0, a.controller)
                r["target_name"] = name
                runs.append(r)
                print(f"{name:12} {behavior:10} fell {str(r['fell']):5} hand {r['hand_distance_final_m']:.3f} m "
                      f"cog {1e3 * r['cog_error_max_after_1s_m']:6.2f} mm slip {1e3 * r['max_slip_m']:5.1f} "
                      f"({1e3 * r['max_slip_after_half_s_m']:4.1f}) mm step {r['max_torque_step_nm']:6.1f} "
                      f"({r['max_torque_step_after_half_s_nm']:6.1f}) N·m ({r['max_torque_step_joint']}) "
                      f"feet out {r['foot_cycles_out_of_contact']}", flush=True)
        print(f"{sum(r['fell'] for r in runs)} of {len(runs)} runs fell (in brackets: after the first 0.5 s)")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(runs, f, indent=1)


def run(behavior_name, goal_xyz, seconds, controller_bin, record=None, tour=None):
    """One run: MuJoCo and a fresh wbc-controller in a private domain; the summary. `tour`:
    (period, goals), the hand's goal set to goals[i] at i·period."""
    frames = fixed_frames()
    m = build(frames)
    d = mujoco.MjData(m)
    joints = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
              for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    stance(m, d, joints, frames)

    text = open(os.path.join(BEHAVIORS, behavior_name + ".toml")).read()
    goal = None
    if goal_xyz:
        goal = np.array(goal_xyz)
        text = re.sub(r"^goal = \[[^\]]*\]", f"goal = [{goal[0]}, {goal[1]}, {goal[2]}]", text, count=1, flags=re.M)
    else:
        found = re.search(r'frame = "r_palm"\ngoal = \[([^\]]*)\]', text)
        goal = np.array([float(x) for x in found.group(1).split(",")]) if found else None
    behavior = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
    behavior.write(text)
    behavior.close()

    domain = f"mujoco-{os.getpid()}-{random.getrandbits(32):08x}"
    recorder = None
    if record:
        wbc = os.path.join(os.path.dirname(controller_bin), "wbc")
        recorder = subprocess.Popen([wbc, "record", "--domain", domain, "--out", record,
                                     "--cycles", str(int(round(seconds * 1000)))],
                                    stdout=subprocess.DEVNULL)
        time.sleep(0.5)
    link = Link(domain)
    own = handshake("humanoid24", joints, 1_000_000)
    link.hs_out.send_copy(own)
    ctl = subprocess.Popen([controller_bin, "--domain", domain, "--behavior", behavior.name, "--no-mlock"],
                           stdout=subprocess.DEVNULL, stderr=open(behavior.name + ".log", "w"))
    try:
        changes = None
        if tour:
            wbc = os.path.join(os.path.dirname(controller_bin), "wbc")
            changes = (wbc, domain, tour[0], tour[1])
        return loop(m, d, frames, joints, link, own, ctl, behavior, goal, behavior_name, seconds, recorder,
                    changes)
    finally:
        if ctl.poll() is None:
            ctl.terminate()
            ctl.wait(timeout=5)
        for f in (behavior.name, behavior.name + ".log"):
            if os.path.exists(f):
                os.unlink(f)


def loop(m, d, frames, joints, link, own, ctl, behavior, goal, behavior_name, seconds, recorder,
         changes=None):
    """Handshake, then the lockstep cycles; the summary. `changes`: (wbc, domain, period,
    goals) for a tour, each change sent with `wbc ctl` while the cycles go on."""
    qadr = np.array([qadr_of(m, n) for n in joints])
    vadr = np.array([m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in joints])
    effort = np.array([m.jnt_actfrcrange[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)][1] for n in joints])
    feet_bodies = [frame_on_body(m, frames, s)[0] for s in ("l_sole", "r_sole")]
    controller = None
    t_end = time.monotonic() + 10
    while controller is None:
        if time.monotonic() > t_end or ctl.poll() is not None:
            sys.exit(f"no controller handshake (log: {behavior.name}.log)")
        s = link.hs_in.receive()
        if s is not None:
            controller = s.payload().contents.session
            link.hs_out.send_copy(own)
        time.sleep(0.01)

    cycles = int(round(seconds / m.opt.timestep))
    last_handshake = time.monotonic()
    feet0 = [frame_pos(m, d, frames, s).copy() for s in ("l_sole", "r_sole")]
    yaw0 = [sole_yaw(m, d, frames, s) for s in ("l_sole", "r_sole")]
    centre = 0.5 * (feet0[0] + feet0[1])
    hand_start = None if goal is None else float(np.linalg.norm(frame_pos(m, d, frames, "r_palm") - goal))
    tau = np.zeros(len(joints))
    prev = None
    step_max, step_joint, step_t = 0.0, "", 0.0
    cog_late, safe, late_step, late_slip, feet_half = 0.0, 0, 0.0, 0.0, None
    cog_max, slip, fell, fell_t, lost, missed = 0.0, 0.0, False, None, 0, 0
    turn = 0.0
    pending, sent = [], 0
    progress = max(cycles // 10, 1) if seconds >= 30 else 0  # long runs say how far they are
    for k in range(cycles):
        if progress and k % progress == 0 and k:
            print(f"  {behavior_name}: {d.time:.0f} of {seconds:.0f} s", file=sys.stderr, flush=True)
        if changes and sent + 1 < len(changes[3]) and d.time >= (sent + 1) * changes[2] - 1e-9:
            sent += 1
            wbc, domain, _, goals = changes
            goal = np.array(goals[sent])
            pending.append(subprocess.Popen(
                [wbc, "ctl", "--domain", domain, "set-goal", "hand", ",".join(f"{x}" for x in goal)],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE))
        for p in [p for p in pending if p.poll() is not None]:
            pending.remove(p)
            if p.returncode != 0:
                sys.exit(f"wbc ctl set-goal failed: {p.stderr.read().decode().strip()}")
        st = State()
        st.seq, st.session, st.dof, st.status = k, own.session, len(joints), STATUS_SIMULATED
        st.time = d.time
        quat = d.qpos[3:7]  # w x y z
        st.base_pose[:] = [*d.qpos[0:3], quat[1], quat[2], quat[3], quat[0]]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat)
        lin = rot.reshape(3, 3).T @ d.qvel[0:3]  # free joint: world linear, body angular
        st.base_twist[:] = [*lin, *d.qvel[3:6]]
        st.q[: len(joints)] = d.qpos[qadr]
        st.v[: len(joints)] = d.qvel[vadr]
        st.tau_applied[: len(joints)] = tau
        feet = contacts(m, d, frames, feet_bodies)
        st.feet[0], st.feet[1] = feet[0], feet[1]
        lost += sum(f.flags & IN_CONTACT == 0 for f in feet)
        if time.monotonic() - last_handshake > 0.2:  # the contract: repeat it every 200 ms
            link.hs_out.send_copy(own)
            last_handshake = time.monotonic()
        st.stamp_ns = time.monotonic_ns()
        link.send(st)
        got, t_send = None, time.monotonic()
        while got is None:
            link.wake_in.timed_wait(iox.Duration.from_millis(5))
            while True:
                s = link.command.receive()
                if s is None:
                    break
                c = s.payload().contents
                if c.session == controller and c.seq == k and c.state_stamp_ns == st.stamp_ns:
                    if c.mode == MODE_NORMAL:
                        got = np.array(c.tau[: len(joints)])
                    else:  # SAFE: the driver's own damping, as wbc-plant's
                        got = -SAFE_DAMPING * d.qvel[vadr]
                        safe += 1
            if got is None and time.monotonic() - t_send > 0.1:
                if ctl.poll() is not None:
                    sys.exit(f"the controller exited (log: {behavior.name}.log)")
                link.send(st)
                t_send = time.monotonic()
                missed += 1
        tau = np.clip(got, -effort, effort)
        if prev is not None and d.time > 0.05:
            dt = np.abs(tau - prev)
            j = int(np.argmax(dt))
            if d.time > 0.5:
                late_step = max(late_step, float(dt[j]))
            if dt[j] > step_max:
                step_max, step_joint, step_t = float(dt[j]), joints[j], d.time
        prev = tau.copy()
        d.qfrc_applied[:] = 0
        d.qfrc_applied[vadr] = tau
        mujoco.mj_step(m, d)
        com = d.subtree_com[1]
        cog_max = max(cog_max, float(np.linalg.norm(com[:2] - centre[:2])))
        if d.time > 1.0:
            cog_late = max(cog_late, float(np.linalg.norm(com[:2] - centre[:2])))
        soles = [frame_pos(m, d, frames, f) for f in ("l_sole", "r_sole")]
        for p, f0 in zip(soles, feet0):
            slip = max(slip, float(np.linalg.norm((p - f0)[:2])))
        for f, y0 in zip(("l_sole", "r_sole"), yaw0):
            turn = max(turn, abs(float(np.angle(np.exp(1j * (sole_yaw(m, d, frames, f) - y0))))))
        if feet_half is None and d.time >= 0.5:
            feet_half = [p.copy() for p in soles]
        if feet_half is not None:
            for p, f0 in zip(soles, feet_half):
                late_slip = max(late_slip, float(np.linalg.norm((p - f0)[:2])))
        tilt = max(np.arccos(np.clip(d.xmat[b][8], -1, 1)) for b in feet_bodies)
        if not fell and (d.qpos[2] < 0.6 or tilt > 0.5):
            fell, fell_t = True, d.time
            break
    for p in pending:
        p.wait(timeout=5)
    ctl.terminate()
    ctl.wait(timeout=5)
    if recorder:
        recorder.wait(timeout=30)
    hand = frame_pos(m, d, frames, "r_palm")
    summary = {
        "engine": f"MuJoCo {mujoco.__version__}",
        "behavior": behavior_name,
        "goal": None if goal is None else goal.tolist(),
        "simulated_s": round(d.time, 3),
        "fell": fell,
        "fell_at_s": fell_t,
        "hand_distance_start_m": hand_start,
        "hand_distance_final_m": None if goal is None else float(np.linalg.norm(hand - goal)),
        "cog_error_max_m": cog_max,
        "cog_error_max_after_1s_m": cog_late,
        "max_slip_m": slip,
        "max_slip_after_half_s_m": late_slip,
        "max_sole_turn_rad": turn,
        "sole_moved_m": [(frame_pos(m, d, frames, f) - f0)[:2].tolist()
                         for f, f0 in zip(("l_sole", "r_sole"), feet0)],
        "sole_turned_rad": [float(np.angle(np.exp(1j * (sole_yaw(m, d, frames, f) - y0))))
                            for f, y0 in zip(("l_sole", "r_sole"), yaw0)],
        "max_torque_step_nm": step_max,
        "max_torque_step_joint": step_joint,
        "max_torque_step_at_s": step_t,
        "max_torque_step_after_half_s_nm": late_step,
        "foot_cycles_out_of_contact": lost,
        "resent_states": missed,
        "safe_cycles": safe,
    }
    return summary


if __name__ == "__main__":
    main()
