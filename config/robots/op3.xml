<!--
  synergait OP3-class humanoid, written for this project (simple primitive geoms, no meshes).

  Facts taken from the ROBOTIS OP3 (link offsets, masses, inertias, joint axes and the XM430-W350
  servo class); see ../../../shared/data/robots/robotis_op3/SOURCE.md. Geometry is approximated
  with boxes and capsules sized to the real links. Everything else (geoms, limits, servo model,
  sensors, collision filtering) is this project's own.

  Frames and units: SI (metres, kilograms, seconds, radians); world Z up, robot X forward, Y left.
  The torso body `body_link` carries the free joint, so the model can be attached into a scene
  (see sim/src/scene.rs) under a name prefix.

  Servos (all 20 joints): MuJoCo `position` actuators = proportional position servo
  (kp 21 N·m/rad), torque limit ±4.1 N·m (XM430-W350 stall torque at 12 V) via forcerange, rotor
  inertia and gearbox losses as joint armature / damping / frictionloss. The servo velocity limit
  (≈ 4.8 rad/s no-load) and bus latency are applied by the harness (config/robots/op3-sim.toml), since
  MJCF has no velocity limit for position actuators.

  Joint limits: ranges estimated for this model (the shared data has none: Menagerie's MJCF sets
  no ranges); they are one-sided where the real joint is (knees) and keep links from passing
  through each other, since self-collision is disabled. To be checked against ROBOTIS' OP3 joint
  limits. Positive directions follow the joint axes below (left/right mirrored as on the real
  robot).

  Sensors: IMU at the torso site `imu` (framequat: world-frame orientation; gyro: rad/s and
  accelerometer: m/s², both in the IMU frame = torso frame), and a touch sensor (normal force, N)
  on each sole site.

  Collision: robot geoms have contype=2 conaffinity=1, so they collide with the floor
  (contype=conaffinity=1) but not with themselves or other robots; the one exception is the two
  soles, which collide with each other (an explicit contact pair, below), since the real feet
  cannot pass through each other and a turning gait that brings them together stubs a toe.
-->
<mujoco model="synergait_op3">
  <compiler angle="radian" autolimits="true"/>
  <!-- No <option> here: the scene that attaches this model sets the time step and integrator
       (sim/src/scene.rs; op3-scene.xml for MuJoCo's own viewer). -->

  <default>
    <joint type="hinge" damping="1.084" armature="0.045" frictionloss="0.03" limited="true"/>
    <position kp="21.1" forcerange="-4.1 4.1" inheritrange="1"/>
    <geom contype="2" conaffinity="1" condim="3" friction="1.0 0.02 0.001" solref="0.004 1"
          rgba="0.25 0.25 0.28 1" density="0"/>
    <site group="4"/>
    <default class="foot">
      <geom type="box" rgba="0.1 0.1 0.1 1" friction="1.0 0.02 0.001"/>
    </default>
  </default>

  <worldbody>
    <body name="body_link" pos="0 0 0.3">
      <freejoint name="root"/>
      <inertial pos="-0.01501 0.00013 0.06582" quat="0.704708 0.704003 0.0667707 -0.0575246"
                mass="1.34928" diaginertia="0.00341264 0.00316574 0.00296931"/>
      <geom name="torso" type="box" pos="-0.016 0 0.068" size="0.056 0.064 0.072"
            rgba="0.85 0.85 0.88 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <body name="head_pan_link" pos="-0.001 0 0.1365">
        <inertial pos="0.00233 0 0.00823" quat="0.663575 0.663575 0.244272 -0.244272" mass="0.01176"
                  diaginertia="4.23401e-06 3.60599e-06 1.65e-06"/>
        <joint name="head_pan" axis="0 0 1" range="-1.8 1.8"/>
        <geom name="neck" type="box" pos="0.004 0 0.015" size="0.016 0.02 0.015"/>
        <body name="head_tilt_link" pos="0.01 0.019 0.0285">
          <inertial pos="0.0023 -0.01863 0.0277" quat="0.997312 0.00973825 0.0726131 -0.00102702"
                    mass="0.13631" diaginertia="0.000107452 8.72266e-05 4.39413e-05"/>
          <joint name="head_tilt" axis="0 -1 0" range="-1.2 1.2"/>
          <geom name="head" type="box" pos="0.0 -0.019 0.03" size="0.03 0.045 0.036"
                rgba="0.85 0.85 0.88 1"/>
          <camera name="egocentric" pos="0.01425 -0.019 0.04975" fovy="43.3" mode="fixed"
                  euler="0 -1.570796 -1.570796"/>
        </body>
      </body>

      <!-- Left arm (+Y side). -->
      <body name="l_sho_pitch_link" pos="-0.001 0.06 0.111">
        <inertial pos="0 0.00823 -0.00233" quat="0.244272 0.663575 0.244272 0.663575" mass="0.01176"
                  diaginertia="4.23401e-06 3.60599e-06 1.65e-06"/>
        <joint name="l_sho_pitch" axis="0 1 0" range="-2.83 2.83"/>
        <geom name="l_shoulder" type="box" pos="0 0.015 -0.004" size="0.02 0.015 0.016"/>
        <body name="l_sho_roll_link" pos="0.019 0.0285 -0.01">
          <inertial pos="-0.01844 0.04514 0.00028" quat="0.501853 0.50038 -0.498173 0.499588" mass="0.17758"
                    diaginertia="0.000234742 0.00022804 3.04183e-05"/>
          <joint name="l_sho_roll" axis="-1 0 0" range="-1.6 1.6"/>
          <geom name="l_upper_arm" type="capsule" fromto="-0.017 0.012 0 -0.017 0.085 0" size="0.016"/>
          <body name="l_el_link" pos="0 0.0904 -0.0001">
            <inertial pos="-0.019 0.07033 0.0038" quat="0.483289 0.51617 -0.51617 0.483289" mass="0.04127"
                      diaginertia="6.8785e-05 6.196e-05 1.2065e-05"/>
            <joint name="l_el" axis="1 0 0" range="-1.6 1.6"/>
            <geom name="l_forearm" type="capsule" fromto="-0.019 0.012 0 -0.019 0.132 0" size="0.014"/>
          </body>
        </body>
      </body>

      <!-- Right arm (-Y side). -->
      <body name="r_sho_pitch_link" pos="-0.001 -0.06 0.111">
        <inertial pos="0 -0.00823 -0.00233" quat="-0.244272 0.663575 -0.244272 0.663575" mass="0.01176"
                  diaginertia="4.23401e-06 3.60599e-06 1.65e-06"/>
        <joint name="r_sho_pitch" axis="0 -1 0" range="-2.83 2.83"/>
        <geom name="r_shoulder" type="box" pos="0 -0.015 -0.004" size="0.02 0.015 0.016"/>
        <body name="r_sho_roll_link" pos="0.019 -0.0285 -0.01">
          <inertial pos="-0.01844 -0.04514 0.00028" quat="0.50038 0.501853 -0.499588 0.498173" mass="0.17758"
                    diaginertia="0.000234742 0.00022804 3.04183e-05"/>
          <joint name="r_sho_roll" axis="-1 0 0" range="-1.6 1.6"/>
          <geom name="r_upper_arm" type="capsule" fromto="-0.017 -0.012 0 -0.017 -0.085 0" size="0.016"/>
          <body name="r_el_link" pos="0 -0.0904 -0.0001">
            <inertial pos="-0.019 -0.07033 0.0038" quat="0.51617 0.483289 -0.483289 0.51617" mass="0.04127"
                      diaginertia="6.8785e-05 6.196e-05 1.2065e-05"/>
            <joint name="r_el" axis="1 0 0" range="-1.6 1.6"/>
            <geom name="r_forearm" type="capsule" fromto="-0.019 -0.012 0 -0.019 -0.132 0" size="0.014"/>
          </body>
        </body>
      </body>

      <!-- Left leg. -->
      <body name="l_hip_yaw_link" pos="0 0.035 0">
        <inertial pos="-0.00157 0 -0.00774" quat="0.499041 0.500957 0.500957 0.499041" mass="0.01181"
                  diaginertia="4.3e-06 4.12004e-06 1.50996e-06"/>
        <joint name="l_hip_yaw" axis="0 0 -1" range="-1.0 1.0"/>
        <geom name="l_hip_yaw_g" type="box" pos="-0.002 0 -0.015" size="0.02 0.012 0.015"/>
        <body name="l_hip_roll_link" pos="-0.024 0 -0.0285">
          <inertial pos="0.00388 0.00028 -0.01214" quat="0.502657 0.490852 0.498494 0.507842" mass="0.17886"
                    diaginertia="0.000125243 0.000108598 4.65693e-05"/>
          <joint name="l_hip_roll" axis="-1 0 0" range="-0.8 0.8"/>
          <geom name="l_hip_roll_g" type="box" pos="0.004 0.002 -0.012" size="0.038 0.02 0.022"/>
          <body name="l_hip_pitch_link" pos="0.0241 0.019 0">
            <inertial pos="0.00059 -0.01901 -0.08408" quat="0.999682 0.0246915 0.00447825 -0.002482"
                      mass="0.11543" diaginertia="0.000104996 9.63044e-05 2.47492e-05"/>
            <joint name="l_hip_pitch" axis="0 1 0" range="-1.9 0.6"/>
            <geom name="l_thigh" type="capsule" fromto="0 -0.019 -0.02 0 -0.019 -0.092" size="0.017"/>
            <body name="l_knee_link" pos="0 0 -0.11015">
              <inertial pos="0 -0.02151 -0.055" mass="0.04015" diaginertia="3.715e-05 2.751e-05 1.511e-05"/>
              <joint name="l_knee" axis="0 1 0" range="-0.05 2.4"/>
              <geom name="l_shin" type="capsule" fromto="0 -0.02 -0.018 0 -0.02 -0.092" size="0.016"/>
              <body name="l_ank_pitch_link" pos="0 0 -0.11">
                <inertial pos="-0.02022 -0.01872 0.01214" quat="0.490852 0.502657 0.507842 0.498494"
                          mass="0.17886" diaginertia="0.000125243 0.000108598 4.65693e-05"/>
                <joint name="l_ank_pitch" axis="0 -1 0" range="-1.3 1.3"/>
                <geom name="l_ankle_g" type="box" pos="-0.02 -0.017 0.012" size="0.038 0.02 0.022"/>
                <body name="l_ank_roll_link" pos="-0.0241 -0.019 0">
                  <inertial pos="0.02373 0.01037 -0.0276" quat="0.0078515 0.707601 0.0113965 0.706477"
                            mass="0.06934" diaginertia="0.000115818 7.87135e-05 4.03389e-05"/>
                  <joint name="l_ank_roll" axis="1 0 0" range="-0.8 0.8"/>
                  <geom name="l_sole" class="foot" pos="0.024 0.0125 -0.0265" size="0.0635 0.039 0.004"/>
                  <site name="l_sole" type="box" pos="0.024 0.0125 -0.0265" size="0.0645 0.040 0.006"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- Right leg. -->
      <body name="r_hip_yaw_link" pos="0 -0.035 0">
        <inertial pos="-0.00157 0 -0.00774" quat="0.499041 0.500957 0.500957 0.499041" mass="0.01181"
                  diaginertia="4.3e-06 4.12004e-06 1.50996e-06"/>
        <joint name="r_hip_yaw" axis="0 0 -1" range="-1.0 1.0"/>
        <geom name="r_hip_yaw_g" type="box" pos="-0.002 0 -0.015" size="0.02 0.012 0.015"/>
        <body name="r_hip_roll_link" pos="-0.024 0 -0.0285">
          <inertial pos="0.00388 -0.00028 -0.01214" quat="0.507842 0.498494 0.490852 0.502657" mass="0.17886"
                    diaginertia="0.000125243 0.000108598 4.65693e-05"/>
          <joint name="r_hip_roll" axis="-1 0 0" range="-0.8 0.8"/>
          <geom name="r_hip_roll_g" type="box" pos="0.004 -0.002 -0.012" size="0.038 0.02 0.022"/>
          <body name="r_hip_pitch_link" pos="0.0241 -0.019 0">
            <inertial pos="0.00059 0.01901 -0.08408" quat="0.999682 -0.0246915 0.00447825 0.002482"
                      mass="0.11543" diaginertia="0.000104996 9.63044e-05 2.47492e-05"/>
            <joint name="r_hip_pitch" axis="0 -1 0" range="-0.6 1.9"/>
            <geom name="r_thigh" type="capsule" fromto="0 0.019 -0.02 0 0.019 -0.092" size="0.017"/>
            <body name="r_knee_link" pos="0 0 -0.11015">
              <inertial pos="0 0.02151 -0.055" mass="0.04015" diaginertia="3.715e-05 2.751e-05 1.511e-05"/>
              <joint name="r_knee" axis="0 -1 0" range="-2.4 0.05"/>
              <geom name="r_shin" type="capsule" fromto="0 0.02 -0.018 0 0.02 -0.092" size="0.016"/>
              <body name="r_ank_pitch_link" pos="0 0 -0.11">
                <inertial pos="-0.02022 0.01872 0.01214" quat="0.498494 0.507842 0.502657 0.490852"
                          mass="0.17886" diaginertia="0.000125243 0.000108598 4.65693e-05"/>
                <joint name="r_ank_pitch" axis="0 1 0" range="-1.3 1.3"/>
                <geom name="r_ankle_g" type="box" pos="-0.02 0.017 0.012" size="0.038 0.02 0.022"/>
                <body name="r_ank_roll_link" pos="-0.0241 0.019 0">
                  <inertial pos="0.02373 -0.01037 -0.0276" quat="-0.0078515 0.707601 -0.0113965 0.706477"
                            mass="0.06934" diaginertia="0.000115818 7.87135e-05 4.03389e-05"/>
                  <joint name="r_ank_roll" axis="1 0 0" range="-0.8 0.8"/>
                  <geom name="r_sole" class="foot" pos="0.024 -0.0125 -0.0265" size="0.0635 0.039 0.004"/>
                  <site name="r_sole" type="box" pos="0.024 -0.0125 -0.0265" size="0.0645 0.040 0.006"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- The two soles collide with each other (the real feet cannot pass through each other), with
       the floor's contact parameters. -->
  <contact>
    <pair name="soles" geom1="l_sole" geom2="r_sole" condim="3" friction="1.0 1.0 0.02 0.001 0.001"
          solref="0.004 1"/>
  </contact>

  <!-- One position servo per joint, listed in Dynamixel ID order (1..20). -->
  <actuator>
    <position name="r_sho_pitch_act" joint="r_sho_pitch"/>
    <position name="l_sho_pitch_act" joint="l_sho_pitch"/>
    <position name="r_sho_roll_act" joint="r_sho_roll"/>
    <position name="l_sho_roll_act" joint="l_sho_roll"/>
    <position name="r_el_act" joint="r_el"/>
    <position name="l_el_act" joint="l_el"/>
    <position name="r_hip_yaw_act" joint="r_hip_yaw"/>
    <position name="l_hip_yaw_act" joint="l_hip_yaw"/>
    <position name="r_hip_roll_act" joint="r_hip_roll"/>
    <position name="l_hip_roll_act" joint="l_hip_roll"/>
    <position name="r_hip_pitch_act" joint="r_hip_pitch"/>
    <position name="l_hip_pitch_act" joint="l_hip_pitch"/>
    <position name="r_knee_act" joint="r_knee"/>
    <position name="l_knee_act" joint="l_knee"/>
    <position name="r_ank_pitch_act" joint="r_ank_pitch"/>
    <position name="l_ank_pitch_act" joint="l_ank_pitch"/>
    <position name="r_ank_roll_act" joint="r_ank_roll"/>
    <position name="l_ank_roll_act" joint="l_ank_roll"/>
    <position name="head_pan_act" joint="head_pan"/>
    <position name="head_tilt_act" joint="head_tilt"/>
  </actuator>

  <sensor>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <touch name="l_sole_touch" site="l_sole"/>
    <touch name="r_sole_touch" site="r_sole"/>
  </sensor>
</mujoco>
