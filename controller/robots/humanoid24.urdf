<?xml version="1.0"?>
<!--
  humanoid24: 24-DOF humanoid for whole-body control tests, after Sentis & Khatib
  (Section 5: 2x6 legs, 2x4 arms, 2 torso, 2 head). Stature 1.65 m, mass 71.0 kg.

  Body-segment parameters: P. de Leva (1996), "Adjustments to Zatsiorsky-Seluyanov's
  segment inertia parameters", J. Biomech. 29(9):1223-1230, Table 4, MALE column
  (mass %, CM position % from the proximal/origin landmark, radii of gyration in % of
  segment length about the sagittal (x, antero-posterior), transverse (y, medio-lateral)
  and longitudinal (segment long axis) axes). Head uses the VERT-CERV row.
  Segment lengths: de Leva's lengths for a 1.741 m male scaled by 1.65/1.741 = 0.947731.
  Masses: mass % x 71.0 kg.

  Segment                     mass%   mass        length    (de Leva table values)
  head+neck (VERT-CERV)       6.94 %   4.9274 kg   L=0.2302 m  CM 50.02 % from proximal  r_sag/trv/lon = 30.3/31.5/26.1 %
  upper trunk (CERV-XYPH)    15.96 %  11.3316 kg   L=0.2294 m  CM 29.99 % from proximal  r_sag/trv/lon = 71.6/45.4/65.9 %
  middle trunk (XYPH-OMPH)   16.33 %  11.5943 kg   L=0.2042 m  CM 45.02 % from proximal  r_sag/trv/lon = 48.2/38.3/46.8 %
  lower trunk (OMPH-MIDH)    11.17 %   7.9307 kg   L=0.1381 m  CM 61.15 % from proximal  r_sag/trv/lon = 61.5/55.1/58.7 %
  upper arm (SJC-EJC) x2      2.71 %   1.9241 kg   L=0.2670 m  CM 57.72 % from proximal  r_sag/trv/lon = 28.5/26.9/15.8 %
  forearm (EJC-WJC) x2        1.62 %   1.1502 kg   L=0.2548 m  CM 45.74 % from proximal  r_sag/trv/lon = 27.6/26.5/12.1 %
  hand (WJC-MET3) x2          0.61 %   0.4331 kg   L=0.0817 m  CM 79.00 % from proximal  r_sag/trv/lon = 62.8/51.3/40.1 %
  thigh (HJC-KJC) x2         14.16 %  10.0536 kg   L=0.4001 m  CM 40.95 % from proximal  r_sag/trv/lon = 32.9/32.9/14.9 %
  shank (KJC-LMAL) x2         4.33 %   3.0743 kg   L=0.4113 m  CM 44.59 % from proximal  r_sag/trv/lon = 25.5/24.9/10.3 %
  foot (HEEL-TTIP) x2         1.37 %   0.9727 kg   L=0.2446 m  CM 44.15 % from proximal  r_sag/trv/lon = 25.7/24.5/12.4 %
  sum of segment masses = 71.0000 kg

  Derived: ankle (LMAL) height above sole = 1.65 - sum(head, trunk, thigh, shank lengths)
  = 0.0366 m (residual; de Leva's chain lengths leave little for the ankle height).
  Small intermediate links carry mass taken from the neighbouring segment (total unchanged):
  hip_yaw_link 0.2 kg + hip_roll_link 0.3 kg from thigh; ankle_link 0.1 kg from shank;
  shoulder_pitch_link 0.1 kg + shoulder_roll_link 0.1 kg from upper arm; neck 0.2 kg from head.
  Link inertia = (remaining link mass) x r^2, principal axes = link axes:
  ixx <- r_sag, iyy <- r_trv, izz <- r_lon for vertical segments; for the foot
  (long axis = x, heel->toe): ixx <- r_lon, iyy <- r_trv, izz <- r_sag.

  Frames: z up, x forward, y left; all joint origins rpy = 0, so the zero posture is
  upright, arms hanging along the body, feet flat; every joint frame is parallel to the world.
  pelvis origin = MIDH (midpoint of hip joint centres), 0.8480 m above the sole
  at zero posture. Hip joint centres at y = +-0.09 (sole centres 0.18 m apart);
  shoulder joint centres at y = +-0.175, 0.035 m below CERV (top of chest frame).
  torso_yaw at OMPH, torso_pitch at XYPH, neck_yaw at CERV, neck_pitch 0.06 m above CERV.
  Control frames (fixed, no inertial): l_/r_sole (sole centre, z = 0 at zero posture),
  l_/r_sole_fl/fr/bl/br (sole corners, 0.22 x 0.1 m, ankle 0.0733 m from the back edge),
  l_/r_palm (palm centre, half a hand length below the wrist), head_top (vertex, 1.65 m), gaze (between the eyes).

  Sign conventions (zero posture; "positive" = positive joint angle):
    rotation about +y takes +x towards -z, i.e. a hanging segment (-z) swings BACKWARD.
    hip_pitch      axis -y : positive = hip flexion (thigh swings forward)
    knee           axis +y : positive = knee flexion (shank swings backward); 0 = straight
    ankle_pitch    axis -y : positive = dorsiflexion (toes up), negative = plantarflexion
                   (feet flat under an upright pelvis: ankle_pitch = knee - hip_pitch)
    torso_pitch    axis +y : positive = forward bend
    neck_pitch     axis +y : positive = nod forward (look down)
    shoulder_pitch axis -y : positive = arm swings forward (flexion)
    elbow          axis -y : positive = elbow flexion (forearm swings forward/up); 0 = straight
    roll joints    axis +x on both sides: positive moves the distal segment towards +y, i.e.
                   abduction (outward) for the LEFT side, adduction for the RIGHT side; the
                   right-side limits are mirrored (right hip_roll -0.6..0.4, right shoulder_roll -2.0..0.3).
    yaw joints     axis +z on both sides: positive = rotation to the left (for a left limb:
                   external rotation; for a right limb: internal rotation).
  Generalized-coordinate order = moving-joint order in this file (depth first):
  left leg, right leg, torso, left arm, right arm, neck.
-->
<robot name="humanoid24">
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0.053646" rpy="0 0 0"/>
      <mass value="7.9307"/>
      <inertia ixx="5.719410e-02" ixy="0" ixz="0" iyy="4.590967e-02" iyz="0" izz="5.210473e-02"/>
    </inertial>
  </link>
  <joint name="l_hip_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="l_hip_yaw_link"/>
    <origin xyz="0 0.09 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="150" velocity="7"/>
  </joint>
  <link name="l_hip_yaw_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1.280000e-04" ixy="0" ixz="0" iyy="1.280000e-04" iyz="0" izz="1.280000e-04"/>
    </inertial>
  </link>
  <joint name="l_hip_roll" type="revolute">
    <parent link="l_hip_yaw_link"/>
    <child link="l_hip_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.6" effort="150" velocity="7"/>
  </joint>
  <link name="l_hip_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="1.920000e-04" ixy="0" ixz="0" iyy="1.920000e-04" iyz="0" izz="1.920000e-04"/>
    </inertial>
  </link>
  <joint name="l_hip_pitch" type="revolute">
    <parent link="l_hip_roll_link"/>
    <child link="l_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="1.6" effort="150" velocity="7"/>
  </joint>
  <link name="l_thigh">
    <inertial>
      <origin xyz="0 0 -0.163854" rpy="0 0 0"/>
      <mass value="9.5536"/>
      <inertia ixx="1.655639e-01" ixy="0" ixz="0" iyy="1.655639e-01" iyz="0" izz="3.395834e-02"/>
    </inertial>
  </link>
  <joint name="l_knee" type="revolute">
    <parent link="l_thigh"/>
    <child link="l_shank"/>
    <origin xyz="0 0 -0.400132" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.6" effort="200" velocity="8"/>
  </joint>
  <link name="l_shank">
    <inertial>
      <origin xyz="0 0 -0.183406" rpy="0 0 0"/>
      <mass value="2.9743"/>
      <inertia ixx="3.272012e-02" ixy="0" ixz="0" iyy="3.119847e-02" iyz="0" izz="5.338374e-03"/>
    </inertial>
  </link>
  <joint name="l_ankle_pitch" type="revolute">
    <parent link="l_shank"/>
    <child link="l_ankle_link"/>
    <origin xyz="0 0 -0.411315" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.7" upper="0.5" effort="100" velocity="8"/>
  </joint>
  <link name="l_ankle_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="3.600000e-05" ixy="0" ixz="0" iyy="3.600000e-05" iyz="0" izz="3.600000e-05"/>
    </inertial>
  </link>
  <joint name="l_ankle_roll" type="revolute">
    <parent link="l_ankle_link"/>
    <child link="l_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="100" velocity="8"/>
  </joint>
  <link name="l_foot">
    <inertial>
      <origin xyz="0.034662 0 -0.018291" rpy="0 0 0"/>
      <mass value="0.9727"/>
      <inertia ixx="8.948879e-04" ixy="0" ixz="0" iyy="3.493473e-03" iyz="0" izz="3.844072e-03"/>
    </inertial>
  </link>
  <joint name="l_sole_fixed" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole"/>
    <origin xyz="0.036667 0 -0.036582" rpy="0 0 0"/>
  </joint>
  <link name="l_sole"/>
  <joint name="l_sole_fl_fixed" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole_fl"/>
    <origin xyz="0.146667 0.05 -0.036582" rpy="0 0 0"/>
  </joint>
  <link name="l_sole_fl"/>
  <joint name="l_sole_fr_fixed" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole_fr"/>
    <origin xyz="0.146667 -0.05 -0.036582" rpy="0 0 0"/>
  </joint>
  <link name="l_sole_fr"/>
  <joint name="l_sole_bl_fixed" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole_bl"/>
    <origin xyz="-0.073333 0.05 -0.036582" rpy="0 0 0"/>
  </joint>
  <link name="l_sole_bl"/>
  <joint name="l_sole_br_fixed" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole_br"/>
    <origin xyz="-0.073333 -0.05 -0.036582" rpy="0 0 0"/>
  </joint>
  <link name="l_sole_br"/>
  <joint name="r_hip_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="r_hip_yaw_link"/>
    <origin xyz="0 -0.09 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="150" velocity="7"/>
  </joint>
  <link name="r_hip_yaw_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1.280000e-04" ixy="0" ixz="0" iyy="1.280000e-04" iyz="0" izz="1.280000e-04"/>
    </inertial>
  </link>
  <joint name="r_hip_roll" type="revolute">
    <parent link="r_hip_yaw_link"/>
    <child link="r_hip_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.4" effort="150" velocity="7"/>
  </joint>
  <link name="r_hip_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="1.920000e-04" ixy="0" ixz="0" iyy="1.920000e-04" iyz="0" izz="1.920000e-04"/>
    </inertial>
  </link>
  <joint name="r_hip_pitch" type="revolute">
    <parent link="r_hip_roll_link"/>
    <child link="r_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="1.6" effort="150" velocity="7"/>
  </joint>
  <link name="r_thigh">
    <inertial>
      <origin xyz="0 0 -0.163854" rpy="0 0 0"/>
      <mass value="9.5536"/>
      <inertia ixx="1.655639e-01" ixy="0" ixz="0" iyy="1.655639e-01" iyz="0" izz="3.395834e-02"/>
    </inertial>
  </link>
  <joint name="r_knee" type="revolute">
    <parent link="r_thigh"/>
    <child link="r_shank"/>
    <origin xyz="0 0 -0.400132" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.6" effort="200" velocity="8"/>
  </joint>
  <link name="r_shank">
    <inertial>
      <origin xyz="0 0 -0.183406" rpy="0 0 0"/>
      <mass value="2.9743"/>
      <inertia ixx="3.272012e-02" ixy="0" ixz="0" iyy="3.119847e-02" iyz="0" izz="5.338374e-03"/>
    </inertial>
  </link>
  <joint name="r_ankle_pitch" type="revolute">
    <parent link="r_shank"/>
    <child link="r_ankle_link"/>
    <origin xyz="0 0 -0.411315" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.7" upper="0.5" effort="100" velocity="8"/>
  </joint>
  <link name="r_ankle_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="3.600000e-05" ixy="0" ixz="0" iyy="3.600000e-05" iyz="0" izz="3.600000e-05"/>
    </inertial>
  </link>
  <joint name="r_ankle_roll" type="revolute">
    <parent link="r_ankle_link"/>
    <child link="r_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="100" velocity="8"/>
  </joint>
  <link name="r_foot">
    <inertial>
      <origin xyz="0.034662 0 -0.018291" rpy="0 0 0"/>
      <mass value="0.9727"/>
      <inertia ixx="8.948879e-04" ixy="0" ixz="0" iyy="3.493473e-03" iyz="0" izz="3.844072e-03"/>
    </inertial>
  </link>
  <joint name="r_sole_fixed" type="fixed">
    <parent link="r_foot"/>
    <child link="r_sole"/>
    <origin xyz="0.036667 0 -0.036582" rpy="0 0 0"/>
  </joint>
  <link name="r_sole"/>
  <joint name="r_sole_fl_fixed" type="fixed">
    <parent link="r_foot"/>
    <child link="r_sole_fl"/>
    <origin xyz="0.146667 0.05 -0.036582" rpy="0 0 0"/>
  </joint>
  <link name="r_sole_fl"/>
  <joint name="r_sole_fr_fixed" type="fixed">
    <parent link="r_foot"/>
    <child link="r_sole_fr"/>
    <origin xyz="0.146667 -0.05 -0.036582" rpy="0 0 0"/>
  </joint>
  <link name="r_sole_fr"/>
  <joint name="r_sole_bl_fixed" type="fixed">
    <parent link="r_foot"/>
    <child link="r_sole_bl"/>
    <origin xyz="-0.073333 0.05 -0.036582" rpy="0 0 0"/>
  </joint>
  <link name="r_sole_bl"/>
  <joint name="r_sole_br_fixed" type="fixed">
    <parent link="r_foot"/>
    <child link="r_sole_br"/>
    <origin xyz="-0.073333 -0.05 -0.036582" rpy="0 0 0"/>
  </joint>
  <link name="r_sole_br"/>
  <joint name="torso_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="abdomen"/>
    <origin xyz="0 0 0.138084" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="150" velocity="5"/>
  </joint>
  <link name="abdomen">
    <inertial>
      <origin xyz="0 0 0.112289" rpy="0 0 0"/>
      <mass value="11.5943"/>
      <inertia ixx="1.123579e-01" ixy="0" ixz="0" iyy="7.094258e-02" iyz="0" izz="1.059256e-01"/>
    </inertial>
  </link>
  <joint name="torso_pitch" type="revolute">
    <parent link="abdomen"/>
    <child link="chest"/>
    <origin xyz="0 0 0.204236" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.25" upper="0.6" effort="150" velocity="5"/>
  </joint>
  <link name="chest">
    <inertial>
      <origin xyz="0 0 0.160635" rpy="0 0 0"/>
      <mass value="11.3316"/>
      <inertia ixx="3.058280e-01" ixy="0" ixz="0" iyy="1.229597e-01" iyz="0" izz="2.590729e-01"/>
    </inertial>
  </link>
  <joint name="l_shoulder_pitch" type="revolute">
    <parent link="chest"/>
    <child link="l_shoulder_pitch_link"/>
    <origin xyz="0 0.175 0.194446" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1" upper="2.5" effort="60" velocity="8"/>
  </joint>
  <link name="l_shoulder_pitch_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="3.600000e-05" ixy="0" ixz="0" iyy="3.600000e-05" iyz="0" izz="3.600000e-05"/>
    </inertial>
  </link>
  <joint name="l_shoulder_roll" type="revolute">
    <parent link="l_shoulder_pitch_link"/>
    <child link="l_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="2" effort="60" velocity="8"/>
  </joint>
  <link name="l_shoulder_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="3.600000e-05" ixy="0" ixz="0" iyy="3.600000e-05" iyz="0" izz="3.600000e-05"/>
    </inertial>
  </link>
  <joint name="l_shoulder_yaw" type="revolute">
    <parent link="l_shoulder_roll_link"/>
    <child link="l_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="60" velocity="8"/>
  </joint>
  <link name="l_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.154098" rpy="0 0 0"/>
      <mass value="1.7241"/>
      <inertia ixx="9.981509e-03" ixy="0" ixz="0" iyy="8.892237e-03" iyz="0" izz="3.067755e-03"/>
    </inertial>
  </link>
  <joint name="l_elbow" type="revolute">
    <parent link="l_upper_arm"/>
    <child link="l_forearm"/>
    <origin xyz="0 0 -0.266976" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.9" effort="40" velocity="10"/>
  </joint>
  <link name="l_forearm">
    <inertial>
      <origin xyz="0 0 -0.116566" rpy="0 0 0"/>
      <mass value="1.1502"/>
      <inertia ixx="5.690409e-03" ixy="0" ixz="0" iyy="5.245864e-03" iyz="0" izz="1.093695e-03"/>
    </inertial>
  </link>
  <joint name="l_wrist_fixed" type="fixed">
    <parent link="l_forearm"/>
    <child link="l_hand"/>
    <origin xyz="0 0 -0.254845" rpy="0 0 0"/>
  </joint>
  <link name="l_hand">
    <inertial>
      <origin xyz="0 0 -0.064539" rpy="0 0 0"/>
      <mass value="0.4331"/>
      <inertia ixx="1.139967e-03" ixy="0" ixz="0" iyy="7.606901e-04" iyz="0" izz="4.647954e-04"/>
    </inertial>
  </link>
  <joint name="l_palm_fixed" type="fixed">
    <parent link="l_hand"/>
    <child link="l_palm"/>
    <origin xyz="0 0 -0.040847" rpy="0 0 0"/>
  </joint>
  <link name="l_palm"/>
  <joint name="r_shoulder_pitch" type="revolute">
    <parent link="chest"/>
    <child link="r_shoulder_pitch_link"/>
    <origin xyz="0 -0.175 0.194446" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1" upper="2.5" effort="60" velocity="8"/>
  </joint>
  <link name="r_shoulder_pitch_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="3.600000e-05" ixy="0" ixz="0" iyy="3.600000e-05" iyz="0" izz="3.600000e-05"/>
    </inertial>
  </link>
  <joint name="r_shoulder_roll" type="revolute">
    <parent link="r_shoulder_pitch_link"/>
    <child link="r_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2" upper="0.3" effort="60" velocity="8"/>
  </joint>
  <link name="r_shoulder_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="3.600000e-05" ixy="0" ixz="0" iyy="3.600000e-05" iyz="0" izz="3.600000e-05"/>
    </inertial>
  </link>
  <joint name="r_shoulder_yaw" type="revolute">
    <parent link="r_shoulder_roll_link"/>
    <child link="r_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="60" velocity="8"/>
  </joint>
  <link name="r_upper_arm">
    <inertial>
      <origin xyz="0 0 -0.154098" rpy="0 0 0"/>
      <mass value="1.7241"/>
      <inertia ixx="9.981509e-03" ixy="0" ixz="0" iyy="8.892237e-03" iyz="0" izz="3.067755e-03"/>
    </inertial>
  </link>
  <joint name="r_elbow" type="revolute">
    <parent link="r_upper_arm"/>
    <child link="r_forearm"/>
    <origin xyz="0 0 -0.266976" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.9" effort="40" velocity="10"/>
  </joint>
  <link name="r_forearm">
    <inertial>
      <origin xyz="0 0 -0.116566" rpy="0 0 0"/>
      <mass value="1.1502"/>
      <inertia ixx="5.690409e-03" ixy="0" ixz="0" iyy="5.245864e-03" iyz="0" izz="1.093695e-03"/>
    </inertial>
  </link>
  <joint name="r_wrist_fixed" type="fixed">
    <parent link="r_forearm"/>
    <child link="r_hand"/>
    <origin xyz="0 0 -0.254845" rpy="0 0 0"/>
  </joint>
  <link name="r_hand">
    <inertial>
      <origin xyz="0 0 -0.064539" rpy="0 0 0"/>
      <mass value="0.4331"/>
      <inertia ixx="1.139967e-03" ixy="0" ixz="0" iyy="7.606901e-04" iyz="0" izz="4.647954e-04"/>
    </inertial>
  </link>
  <joint name="r_palm_fixed" type="fixed">
    <parent link="r_hand"/>
    <child link="r_palm"/>
    <origin xyz="0 0 -0.040847" rpy="0 0 0"/>
  </joint>
  <link name="r_palm"/>
  <joint name="neck_yaw" type="revolute">
    <parent link="chest"/>
    <child link="neck"/>
    <origin xyz="0 0 0.229446" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="6"/>
  </joint>
  <link name="neck">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="1.280000e-04" ixy="0" ixz="0" iyy="1.280000e-04" iyz="0" izz="1.280000e-04"/>
    </inertial>
  </link>
  <joint name="neck_pitch" type="revolute">
    <parent link="neck"/>
    <child link="head"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.6" effort="10" velocity="6"/>
  </joint>
  <link name="head">
    <inertial>
      <origin xyz="0 0 0.055056" rpy="0 0 0"/>
      <mass value="4.7274"/>
      <inertia ixx="2.300027e-02" ixy="0" ixz="0" iyy="2.485815e-02" iyz="0" izz="1.706588e-02"/>
    </inertial>
  </link>
  <joint name="head_top_fixed" type="fixed">
    <parent link="head"/>
    <child link="head_top"/>
    <origin xyz="0 0 0.170204" rpy="0 0 0"/>
  </joint>
  <link name="head_top"/>
  <joint name="gaze_fixed" type="fixed">
    <parent link="head"/>
    <child link="gaze"/>
    <origin xyz="0.09 0 0.055204" rpy="0 0 0"/>
  </joint>
  <link name="gaze"/>
</robot>
