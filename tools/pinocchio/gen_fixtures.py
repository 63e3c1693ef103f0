"""Generate Pinocchio reference data for the Rust rigid-body-dynamics tests.

Usage (from the repository root, with `pip install pin example-robot-data`):

    python tools/pinocchio/gen_fixtures.py --out controller/tests/fixtures/pinocchio

Writes one `<tag>.json` per entry of MODELS below. Each file holds the model
summary and 6 samples (sample 0 = neutral configuration with v = a = 0) of
mass matrix, nonlinear effects, gravity, RNEA, ABA, centre of mass (position,
velocity, drift, Jacobian) and, per frame, world placement, LOCAL_WORLD_ALIGNED
Jacobian and classical-acceleration drift (a = 0). Output is deterministic.
"""

import argparse
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

REPO = Path(__file__).resolve().parents[2]
SEED = 20240611
N_SAMPLES = 6

# (tag, URDF path relative to the repo root, floating base?, frame names)
MODELS = [
    ("g1_29dof", "controller/tests/fixtures/urdf/g1_29dof.urdf", True,
     ["left_rubber_hand", "right_rubber_hand", "left_ankle_roll_link",
      "right_ankle_roll_link", "pelvis"]),
    ("talos_full_v2", "controller/tests/fixtures/urdf/talos_full_v2.urdf", True,
     ["gripper_left_base_link", "gripper_right_base_link", "left_sole_link",
      "right_sole_link"]),
    ("humanoid24_fixed", "controller/robots/humanoid24.urdf", False,
     ["r_palm", "l_palm", "head_top", "l_sole", "r_sole", "r_sole_fl"]),
    ("humanoid24_floating", "controller/robots/humanoid24.urdf", True,
     ["r_palm", "l_palm", "head_top", "l_sole", "r_sole", "r_sole_fl"]),
    ("arm7_fixed", "controller/robots/arm7.urdf", False, ["tool"]),
]


def lst(x):
    """numpy array -> nested lists of Python floats (full precision in JSON)."""
    return np.asarray(x, dtype=float).tolist()


def urdf_total_mass(path):
    """Sum of the masses of ALL links in the URDF (links without <inertial> count 0)."""
    root = ET.parse(path).getroot()
    return sum(float(m.get("value")) for m in root.findall("link/inertial/mass"))


def random_sample(model, rng):
    """Random q (inside joint limits), v, a, tau."""
    q = np.zeros(model.nq)
    for jm in model.joints[1:]:
        i, kind = jm.idx_q, jm.shortname()
        if kind == "JointModelFreeFlyer":
            quat = rng.standard_normal(4)
            q[i:i + 3] = rng.uniform(-1.0, 1.0, 3)
            q[i + 3:i + 7] = quat / np.linalg.norm(quat)  # x, y, z, w
        elif jm.nq == 1:
            lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            if not (np.isfinite(lo) and np.isfinite(hi)) or max(abs(lo), abs(hi)) > 1e10:
                lo, hi = -math.pi, math.pi
            q[i] = rng.uniform(lo, hi)
        elif jm.nq == 2 and jm.nv == 1:  # continuous joint: (cos, sin)
            th = rng.uniform(-math.pi, math.pi)
            q[i:i + 2] = [math.cos(th), math.sin(th)]
        else:
            raise NotImplementedError(kind)
    v = rng.standard_normal(model.nv)
    a = rng.standard_normal(model.nv)
    tau = 10.0 * rng.standard_normal(model.nv)
    return q, v, a, tau


def com_terms(model, data, q, v, floating):
    """COM position / velocity / drift / Jacobian over ALL links.

    With a fixed base, Pinocchio merges the root link (and links welded to it by
    fixed joints) into model.inertias[0] (the universe) and its centerOfMass /
    jacobianCenterOfMass leave that body out (data.mass[0] is the moving mass
    only). We add it back: it is fixed, so it contributes a constant COM and no
    velocity, acceleration or Jacobian columns. With a free-flyer the root link
    hangs on the root joint, model.inertias[0] is empty, nothing is corrected.
    """
    zero = np.zeros(model.nv)
    pin.centerOfMass(model, data, q, v, zero)
    m_sub = data.mass[0]
    com, vcom, acom = data.com[0].copy(), data.vcom[0].copy(), data.acom[0].copy()
    jcom = pin.jacobianCenterOfMass(model, data, q).copy()
    if not floating:
        m0, c0 = model.inertias[0].mass, model.inertias[0].lever
        total = m_sub + m0
        com = (m_sub * com + m0 * c0) / total
        vcom, acom, jcom = (m_sub / total) * vcom, (m_sub / total) * acom, (m_sub / total) * jcom
    else:
        total = m_sub
    return total, com, vcom, acom, jcom


def frame_terms(model, data, q, v, fids):
    """World placement, LOCAL_WORLD_ALIGNED Jacobian and drift (a = 0) per frame."""
    LWA = pin.LOCAL_WORLD_ALIGNED
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    out = {}
    for name, fid in fids.items():
        drift = pin.getFrameClassicalAcceleration(model, data, fid, LWA)
        out[name] = {"position": lst(data.oMf[fid].translation),
                     "rotation": lst(data.oMf[fid].rotation),
                     "drift": lst(np.concatenate([drift.linear, drift.angular]))}
    for name, fid in fids.items():  # separate pass: Jacobians recompute kinematics
        out[name]["jacobian"] = lst(pin.computeFrameJacobian(model, data, q, fid, LWA))
    return out


def generate(tag, urdf, floating, frames):
    path = REPO / urdf
    model = (pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()) if floating
             else pin.buildModelFromUrdf(str(path)))
    data = model.createData()
    for f in frames:
        assert model.existFrame(f), f"{tag}: no frame {f}"
    fids = {f: model.getFrameId(f) for f in frames}
    continuous = [model.names[j] for j in range(1, model.njoints)
                  if model.joints[j].nq == 2 and model.joints[j].nv == 1]
    if continuous:
        print(f"  {tag}: continuous joints (nq=2 cos/sin): {continuous}")
    total_mass = urdf_total_mass(path)
    rng = np.random.default_rng(SEED)
    samples, roundtrip, asym = [], 0.0, 0.0
    for k in range(N_SAMPLES):
        if k == 0:
            q, v = pin.neutral(model), np.zeros(model.nv)
            a, tau = np.zeros(model.nv), 10.0 * rng.standard_normal(model.nv)
        else:
            q, v, a, tau = random_sample(model, rng)
        M = pin.crba(model, data, q).copy()
        asym = max(asym, float(np.abs(M - M.T).max()))
        M = np.triu(M) + np.triu(M, 1).T  # symmetrize (crba may fill the upper part only)
        nle = pin.nonLinearEffects(model, data, q, v).copy()
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        tau_id = pin.rnea(model, data, q, v, a).copy()
        ddq = pin.aba(model, data, q, v, tau).copy()
        roundtrip = max(roundtrip, float(np.abs(pin.aba(model, data, q, v, tau_id) - a).max()))
        m_com, com, vcom, acom, jcom = com_terms(model, data, q, v, floating)
        assert abs(m_com - total_mass) < 1e-9 * total_mass, (tag, m_com, total_mass)
        samples.append({
            "q": lst(q), "v": lst(v), "a": lst(a), "tau": lst(tau),
            "mass_matrix": lst(M), "nonlinear_effects": lst(nle), "gravity": lst(g),
            "rnea": lst(tau_id), "aba": lst(ddq),
            "com": lst(com), "com_velocity": lst(vcom), "com_drift": lst(acom),
            "com_jacobian": lst(jcom),
            "frames": frame_terms(model, data, q, v, fids),
        })
    first = 2 if floating else 1  # skip "universe" and the free-flyer "root_joint"
    return {
        "model": tag, "urdf": urdf, "floating": floating,
        "pinocchio_version": pin.__version__, "nq": model.nq, "nv": model.nv,
        "joint_names": list(model.names)[first:],
        "total_mass": total_mass, "frame_names": frames, "samples": samples,
        "checks": {"max_abs_aba_of_rnea_minus_a": roundtrip,
                   "max_abs_crba_minus_transpose": asym,
                   "continuous_joints": continuous},
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path, help="output directory")
    ap.add_argument("--only", nargs="*", help="generate only these tags")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for tag, urdf, floating, frames in MODELS:
        if args.only and tag not in args.only:
            continue
        doc = generate(tag, urdf, floating, frames)
        with open(args.out / f"{tag}.json", "w") as f:
            json.dump(doc, f)
            f.write("\n")
        print(f"{tag}: nq={doc['nq']} nv={doc['nv']} joints={len(doc['joint_names'])} "
              f"checks={doc['checks']}")


if __name__ == "__main__":
    main()
