<!--
  tandem: the ONE robot model (Nao-scale torso + two arms), shared by MuJoCo (simulator) and
  Pinocchio (robot agents, pinocchio.buildModelFromMJCF).

  Frames: the `torso` body frame sits at the robot's CoM, z_c = 0.315 m above the floor,
  x forward, y left, z up. Its inertial is offset so that the CoM of the WHOLE robot
  (torso + both arms, 5.1 kg) is at the torso frame origin in the nominal posture q = 0.

  Nominal posture q = 0 is the paper's Fig. 1 carrying posture: upper arm straight down,
  forearm forward (elbow at 90 deg), and a short hand link hanging down to the grip point.
  The hand grip points (bodies `l_hand`, `r_hand`; sites `l_hand_site`, `r_hand_site`) are then at
  (0.10, +-0.098, -0.065) m in the torso frame, i.e. 0.25 m above the floor (table top height)
  and 0.10 m ahead of the CoM (x1_href of the paper).

  Joints (all hinges, rad): l/r_shoulder_pitch (axis y), l/r_shoulder_roll (axis x),
  l/r_elbow (axis y) like Nao's arm, plus l/r_wrist_pitch (axis y). Positive pitch about +y
  swings the hand down/backwards.

  Why a wrist pitch: with Nao-like PD gains on shoulder/elbow, the vertical table load
  (up to ~12 N per robot) only gives a few degrees of position error, while the low-gain
  wrist servo with the hand hanging 6 cm below it makes the grip point compliant ALONG THE
  CARRYING AXIS ONLY (a vertical force has no lever arm on the wrist). The simulator sets the
  wrist gain so the hand stiffness is ArmConfig.hand_stiffness (50-100 N/m, the paper's range);
  see common/robot_model.py. The hand link leans back by 1.05 cm over its 6 cm: with the
  default gains this cancels the horizontal hand motion a vertical load causes through the
  shoulder and elbow (compliance cross term C_xz = 0), so the table load does not build an
  internal push/pull between the robots.

  Masses (kg): torso 4.5, per arm: shoulder 0.05, upper arm 0.10, forearm 0.10, hand 0.05
  (total 5.1 = ModelConfig.M). Actuators are PD position servos (gains overridden by the
  simulator from ArmConfig). Sensors: torso IMU, shoulder force/torque sensors
  (interaction wrench between torso and arm, for the measured ZMP, eq. A.7).
-->
<mujoco model="tandem_robot">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <joint damping="0.0" armature="0.002"/>
    <geom contype="2" conaffinity="0" group="1" density="0" rgba="0.85 0.85 0.9 1"/>
    <site group="3" size="0.01"/>
    <position ctrlrange="-3.2 3.2" forcerange="-5 5"/>
  </default>

  <worldbody>
    <body name="torso" pos="0 0 0.315">
      <inertial pos="-0.0047756 0 -0.0032" mass="4.5" diaginertia="0.035 0.03 0.015"/>
      <geom name="torso_geom" type="box" size="0.05 0.075 0.11" pos="-0.01 0 0.0"/>
      <geom name="head_geom" type="sphere" size="0.06" pos="-0.01 0 0.18"/>
      <geom name="pelvis_geom" type="box" size="0.045 0.07 0.06" pos="-0.01 0 -0.16"/>
      <site name="torso_imu" pos="0 0 0"/>

      <!-- left arm -->
      <body name="l_shoulder" pos="0 0.098 0.1">
        <inertial pos="0 0 0" mass="0.05" diaginertia="2e-5 2e-5 2e-5"/>
        <joint name="l_shoulder_pitch" axis="0 1 0" range="-2.08 2.08"/>
        <site name="l_shoulder_ft" pos="0 0 0"/>
        <body name="l_upper_arm" pos="0 0 0">
          <inertial pos="0 0 -0.0525" mass="0.10" diaginertia="1.0e-4 1.0e-4 2e-5"/>
          <joint name="l_shoulder_roll" axis="1 0 0" range="-0.31 1.33"/>
          <geom name="l_upper_arm_geom" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.105"/>
          <body name="l_forearm" pos="0 0 -0.105">
            <inertial pos="0.05525 0 0" mass="0.10" diaginertia="2e-5 1.1e-4 1.1e-4"/>
            <joint name="l_elbow" axis="0 1 0" range="-1.2 1.5"/>
            <geom name="l_forearm_geom" type="capsule" size="0.018" fromto="0 0 0 0.1105 0 0"/>
            <body name="l_wrist" pos="0.1105 0 0">
              <inertial pos="-0.005 0 -0.03" mass="0.04" diaginertia="1.5e-5 1.5e-5 5e-6"/>
              <joint name="l_wrist_pitch" axis="0 1 0" range="-1.0 1.0"/>
              <geom name="l_wrist_geom" type="capsule" size="0.015" fromto="0 0 0 -0.0105 0 -0.06"/>
              <body name="l_hand" pos="-0.0105 0 -0.06">
                <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
                <site name="l_hand_site" pos="0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- right arm (mirror of the left one about the sagittal plane) -->
      <body name="r_shoulder" pos="0 -0.098 0.1">
        <inertial pos="0 0 0" mass="0.05" diaginertia="2e-5 2e-5 2e-5"/>
        <joint name="r_shoulder_pitch" axis="0 1 0" range="-2.08 2.08"/>
        <site name="r_shoulder_ft" pos="0 0 0"/>
        <body name="r_upper_arm" pos="0 0 0">
          <inertial pos="0 0 -0.0525" mass="0.10" diaginertia="1.0e-4 1.0e-4 2e-5"/>
          <joint name="r_shoulder_roll" axis="1 0 0" range="-1.33 0.31"/>
          <geom name="r_upper_arm_geom" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.105"/>
          <body name="r_forearm" pos="0 0 -0.105">
            <inertial pos="0.05525 0 0" mass="0.10" diaginertia="2e-5 1.1e-4 1.1e-4"/>
            <joint name="r_elbow" axis="0 1 0" range="-1.2 1.5"/>
            <geom name="r_forearm_geom" type="capsule" size="0.018" fromto="0 0 0 0.1105 0 0"/>
            <body name="r_wrist" pos="0.1105 0 0">
              <inertial pos="-0.005 0 -0.03" mass="0.04" diaginertia="1.5e-5 1.5e-5 5e-6"/>
              <joint name="r_wrist_pitch" axis="0 1 0" range="-1.0 1.0"/>
              <geom name="r_wrist_geom" type="capsule" size="0.015" fromto="0 0 0 -0.0105 0 -0.06"/>
              <body name="r_hand" pos="-0.0105 0 -0.06">
                <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
                <site name="r_hand_site" pos="0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="l_shoulder_pitch" joint="l_shoulder_pitch" kp="8" kv="0.2"/>
    <position name="l_shoulder_roll" joint="l_shoulder_roll" kp="8" kv="0.2"/>
    <position name="l_elbow" joint="l_elbow" kp="8" kv="0.2"/>
    <position name="l_wrist_pitch" joint="l_wrist_pitch" kp="0.15" kv="0.01"/>
    <position name="r_shoulder_pitch" joint="r_shoulder_pitch" kp="8" kv="0.2"/>
    <position name="r_shoulder_roll" joint="r_shoulder_roll" kp="8" kv="0.2"/>
    <position name="r_elbow" joint="r_elbow" kp="8" kv="0.2"/>
    <position name="r_wrist_pitch" joint="r_wrist_pitch" kp="0.15" kv="0.01"/>
  </actuator>

  <sensor>
    <accelerometer name="imu_acc" site="torso_imu"/>
    <gyro name="imu_gyro" site="torso_imu"/>
    <force name="l_shoulder_force" site="l_shoulder_ft"/>
    <torque name="l_shoulder_torque" site="l_shoulder_ft"/>
    <force name="r_shoulder_force" site="r_shoulder_ft"/>
    <torque name="r_shoulder_torque" site="r_shoulder_ft"/>
  </sensor>
</mujoco>
