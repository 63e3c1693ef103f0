"""Reference values from Pinocchio for every URDF of example-robot-data, fixed and floating.

Usage (from the repository root):

    python -m venv /tmp/pin && /tmp/pin/bin/pip install pin==4.1.0 numpy
    tools/pinocchio/fetch_corpus.sh            # the URDFs, into target/corpus/robots
    /tmp/pin/bin/python tools/pinocchio/gen_corpus.py \
        --robots target/corpus/robots --out controller/tests/fixtures/corpus

Writes `index.json` (every URDF's path and sha256, and what Pinocchio made of it, fixed and
floating) and one `<case>.json` per model Pinocchio loads, with 3 random states (q within
the limits, v, a standard normal): mass matrix, nonlinear effects h, gravity g, RNEA,
centre of mass and its Jacobian (Pinocchio's convention: on a fixed base, only the moving
bodies), and one frame's placement and LOCAL_WORLD_ALIGNED Jacobian. Only numbers are
written: the URDFs themselves (each under its own licence) are read from the installed
package by the test. Configurations are written one angle per joint (a continuous joint's
cos/sin pair as its angle), in Pinocchio's joint order, with the joint names; the test
matches joints by name. Output is deterministic.
"""

import argparse
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

SEED = 20261219
N_SAMPLES = 3


def lst(x):
    return np.asarray(x, dtype=float).tolist()


def case_name(rel, floating):
    stem = rel.replace("/", "__").removesuffix(".urdf")
    return f"{stem}__{'floating' if floating else 'fixed'}"


def random_state(model, rng):
    """Pinocchio q, our q (one angle per joint), v, a."""
    q = np.zeros(model.nq)
    ours = []
    for jm in model.joints[1:]:
        i = jm.idx_q
        if jm.shortname() == "JointModelFreeFlyer":
            quat = rng.standard_normal(4)
            q[i:i + 3] = rng.uniform(-1.0, 1.0, 3)
            q[i + 3:i + 7] = quat / np.linalg.norm(quat)  # x, y, z, w
            ours.extend(q[i:i + 7])
        elif jm.nq == 1:
            lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            if not (np.isfinite(lo) and np.isfinite(hi)) or max(abs(lo), abs(hi)) > 1e10:
                lo, hi = -math.pi, math.pi
            q[i] = rng.uniform(lo, hi)
            ours.append(q[i])
        elif jm.nq == 2 and jm.nv == 1:  # continuous: (cos, sin)
            th = rng.uniform(-math.pi, math.pi)
            q[i:i + 2] = [math.cos(th), math.sin(th)]
            ours.append(th)
        else:
            raise NotImplementedError(jm.shortname())
    return q, np.array(ours), rng.standard_normal(model.nv), rng.standard_normal(model.nv)


def pick_frame(model):
    """The last link frame (deepest in Pinocchio's order) that a joint moves, else the last."""
    body = [f for f in model.frames if f.type == pin.FrameType.BODY]
    moving = [f for f in body if f.parentJoint > 0]
    return (moving or body)[-1].name


def generate(path, floating):
    model = (pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()) if floating
             else pin.buildModelFromUrdf(str(path)))
    data = model.createData()
    frame = pick_frame(model)
    fid = model.getFrameId(frame)
    rng = np.random.default_rng(SEED)
    first = 2 if floating else 1
    samples = []
    for _ in range(N_SAMPLES):
        q, q_ours, v, a = random_state(model, rng)
        M = pin.crba(model, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(model, data, q, v).copy()
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        tau = pin.rnea(model, data, q, v, a).copy()
        s = {"q": lst(q_ours), "v": lst(v), "a": lst(a), "mass_matrix": lst(M),
             "nonlinear_effects": lst(h), "gravity": lst(g), "rnea": lst(tau)}
        if model.nv > 0:
            pin.centerOfMass(model, data, q)
            if data.mass[0] > 0:
                s["com"] = lst(data.com[0])
                s["com_jacobian"] = lst(pin.jacobianCenterOfMass(model, data, q))
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        s["frame_position"] = lst(data.oMf[fid].translation)
        s["frame_rotation"] = lst(data.oMf[fid].rotation)
        s["frame_jacobian"] = lst(
            pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED))
        samples.append(s)
    return {
        "nq": model.nq, "nv": model.nv,
        "joint_names": list(model.names)[first:],
        "mass": float(sum(model.inertias[j].mass for j in range(model.njoints))),
        "frame": frame, "samples": samples,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", required=True, type=Path,
                    help="example-robot-data's robots/ folder")
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    index = {"package": "example-robot-data==6.0.0", "pinocchio": pin.__version__,
             "seed": SEED, "urdfs": []}
    for path in sorted(args.robots.rglob("*.urdf")):
        rel = path.relative_to(args.robots).as_posix()
        entry = {"path": rel, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
        for floating in (False, True):
            name = case_name(rel, floating)
            try:
                doc = generate(path, floating)
            except Exception as e:  # Pinocchio refuses: the test expects nothing then
                entry["floating" if floating else "fixed"] = {"refused": str(e)}
                print(f"{name}: Pinocchio refuses: {e}")
                continue
            doc["urdf"] = rel
            with open(args.out / f"{name}.json", "w") as f:
                json.dump(doc, f)
                f.write("\n")
            entry["floating" if floating else "fixed"] = {"case": name, "nq": doc["nq"],
                                                           "nv": doc["nv"]}
            print(f"{name}: nq={doc['nq']} nv={doc['nv']} frame={doc['frame']}")
        index["urdfs"].append(entry)
    with open(args.out / "index.json", "w") as f:
        json.dump(index, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
