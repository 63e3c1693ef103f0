"""Time MuJoCo's mj_step on the repository's humanoid (controller/robots/humanoid24.urdf)
standing on a floor, for a side-by-side with `wbc plant bench` (docs/contact.md).

The same robot as the plant's: a free base, 24 joints (nv = 30), contact only at the four
corners of each sole (small spheres at the URDF's sole corner frames), friction 0.7,
1 ms step, MuJoCo's default solver. The joints are held at the built-in stance by position
actuators. Prints the contacts in the last step, the base height, and µs per mj_step.

    python3 -m venv venv && venv/bin/pip install mujoco
    venv/bin/python docs/bench/mujoco_step.py [steps]
"""

import os
import sys
import time

import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
URDF = os.path.join(HERE, "..", "..", "controller", "robots", "humanoid24.urdf")
# Sole corners in the foot link's frame (the URDF's <side>_sole_<corner>_fixed origins).
CORNERS = [(0.146667, 0.05), (0.146667, -0.05), (-0.073333, 0.05), (-0.073333, -0.05)]
SOLE_Z = -0.036582
RADIUS = 0.002
# Joint position servo gains, N·m/rad and N·m·s/rad.
KP, KV = 3000.0, 60.0
# The built-in stance (controller::model::builtin::humanoid_stance, before its CoM shift).
STANCE = {"knee": 0.4, "elbow": 0.3, "hip_pitch": 0.2, "ankle_pitch": 0.2}


def build():
    spec = mujoco.MjSpec.from_file(URDF)
    spec.option.timestep = 1e-3
    spec.worldbody.first_body().add_freejoint()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    for side in ("l", "r"):
        foot = spec.body(f"{side}_foot")
        for x, y in CORNERS:
            foot.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[RADIUS, 0, 0],
                pos=[x, y, SOLE_Z + RADIUS],
                friction=[0.7, 0.005, 0.0001],
            )
    for j in spec.joints:
        if j.type == mujoco.mjtJoint.mjJNT_HINGE:
            spec.add_actuator(
                target=j.name,
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                gainprm=[KP] + [0] * 9,
                biasprm=[0, -KP, -KV] + [0] * 7,
            )
    return spec.compile()


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    m = build()
    d = mujoco.MjData(m)
    for a in range(m.nu):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, m.actuator_trnid[a, 0])
        q = next((v for k, v in STANCE.items() if name.endswith(k)), 0.0)
        d.qpos[m.jnt_qposadr[m.actuator_trnid[a, 0]]] = q
        d.ctrl[a] = q
    mujoco.mj_kinematics(m, d)
    feet = [i for i in range(m.ngeom) if m.geom_type[i] == mujoco.mjtGeom.mjGEOM_SPHERE]
    d.qpos[2] -= min(d.geom_xpos[i][2] for i in feet) - RADIUS
    mujoco.mj_forward(m, d)
    mujoco.mj_step(m, d, nstep=500)  # settle
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=steps)
    batch = (time.perf_counter() - t0) / steps * 1e6
    each = np.empty(2000)
    for i in range(each.size):
        t = time.perf_counter_ns()
        mujoco.mj_step(m, d)
        each[i] = (time.perf_counter_ns() - t) * 1e-3
    print(
        f"MuJoCo {mujoco.__version__} mj_step (dt 1 ms), humanoid24 (nv = {m.nv}), "
        f"{d.ncon} contacts, base z {d.qpos[2]:.4f} m"
    )
    print(
        f"  {steps} steps in one call: {batch:.1f} µs per step, {1e3 / batch:.1f}× real time; "
        f"per call (Python overhead included): median {np.median(each):.1f} µs, "
        f"p99 {np.percentile(each, 99):.1f} µs"
    )


if __name__ == "__main__":
    main()
