<!--
  Booster T1 for hybridmimic-rl.

  Written for this project from the published T1 facts (link masses, inertias, joint axes,
  ranges, torque limits; see docs/ROBOT.md for the sources).  Differences from the public
  description, all deliberate:
    * torque (`motor`) actuators with ctrlrange = torque limit, so that u = u_FF + u_PD is
      explicit (paper eq. 5);
    * reflected motor armature per joint class (Booster's actuator data) and joint friction;
    * primitive collision geoms only, robot-vs-floor contacts only (no self-collision);
    * a site at the centre of each foot sole: the contact point of the centroidal model;
    * an IMU site on the trunk and a floor.
  Actuator order == hinge-joint order == dof order 6..28 (B^dagger selects rows 6..28).
-->
<mujoco model="booster_t1_hybridmimic">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" iterations="10" ls_iterations="20"/>
  <size memory="2M"/>

  <default>
    <default class="robot">
      <joint frictionloss="0.1" damping="0"/>
      <geom contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001" rgba="0.45 0.47 0.5 1"/>
      <site group="4" size="0.01" rgba="0.9 0.2 0.2 1"/>
      <!-- joint classes: armature = reflected rotor inertia of the motor driving the joint -->
      <default class="head"><joint armature="0.0283"/></default>
      <default class="arm"><joint armature="0.0283"/></default>
      <default class="waist"><joint armature="0.0478"/></default>
      <default class="hip_pitch"><joint armature="0.0524"/></default>
      <default class="hip_rollyaw"><joint armature="0.0478"/></default>
      <default class="knee"><joint armature="0.0636"/></default>
      <default class="ankle"><joint armature="0.068"/></default>
      <default class="foot">
        <geom type="box" size="0.1115 0.05 0.015" pos="0.01 0 -0.015" rgba="0.2 0.2 0.22 1"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512" rgb1="0.32 0.34 0.38" rgb2="0.25 0.27 0.3"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="1" condim="3" friction="1.0 0.005 0.0001"/>

    <body name="Trunk" pos="0 0 0.665" childclass="robot">
      <freejoint name="root"/>
      <inertial mass="11.7" pos="0.0551365 -1.42058e-06 0.105062" quat="0.99996 1.40561e-05 -0.00899532 -1.39249e-05" diaginertia="0.0915404 0.0767787 0.0556055"/>
      <site name="imu" pos="0 0 0"/>
      <geom name="trunk" type="box" size="0.075 0.1 0.15" pos="0.06 0 0.12"/>

      <body name="H1" pos="0.0625 0 0.243">
        <inertial mass="0.44391" pos="-0.000508 -0.001403 0.057432" quat="0.763881 -0.0132172 0.00173419 0.645219" diaginertia="0.000241549 0.00022351 0.000149941"/>
        <joint name="AAHead_yaw" class="head" axis="0 0 1" range="-1.57 1.57"/>
        <body name="H2" pos="0 0 0.06185">
          <inertial mass="0.631019" pos="0.007802 0.001262 0.098631" quat="0.988453 0.106172 -0.0745686 -0.0782786" diaginertia="0.00203553 0.00192467 0.00172381"/>
          <joint name="Head_pitch" class="head" axis="0 1 0" range="-0.35 1.22"/>
          <geom name="head" type="sphere" size="0.08" pos="0.01 0 0.11"/>
        </body>
      </body>

      <body name="AL1" pos="0.0575 0.1063 0.219">
        <inertial mass="0.53" pos="-0.000677 0.044974 0" quat="0.50423 0.495734 -0.50423 0.495734" diaginertia="0.001367 0.00129329 0.000292711"/>
        <joint name="Left_Shoulder_Pitch" class="arm" axis="0 1 0" range="-3.31 1.22"/>
        <body name="AL2" pos="0 0.047 0">
          <inertial mass="0.16" pos="0.003862 0.037976 0" quat="0.487991 0.511727 -0.487991 0.511727" diaginertia="0.000401 0.00034538 0.00017662"/>
          <joint name="Left_Shoulder_Roll" class="arm" axis="1 0 0" range="-1.74 1.57"/>
          <body name="AL3" pos="0.00025 0.0605 0">
            <inertial mass="1.02" pos="0 0.085353 -9.9e-05" quat="0.70641 0.707803 0 0" diaginertia="0.012869 0.012798 0.000620953"/>
            <joint name="Left_Elbow_Pitch" class="arm" axis="0 1 0" range="-2.27 2.27"/>
            <geom name="left_upper_arm" type="capsule" size="0.03 0.06" pos="0 0.05 0" zaxis="0 1 0"/>
            <body name="left_hand_link" pos="0 0.1471 0">
              <inertial mass="0.327214" pos="-0.000108 0.109573 0.000591" quat="0.707866 0.706347 -5.22939e-05 -0.000214913" diaginertia="0.008159 0.00813104 0.000214962"/>
              <joint name="Left_Elbow_Yaw" class="arm" axis="0 0 1" range="-2.44 0"/>
              <geom name="left_forearm" type="capsule" size="0.03 0.075" pos="0 0.13 0" zaxis="0 1 0"/>
              <site name="left_hand" pos="0 0.22 0"/>
            </body>
          </body>
        </body>
      </body>

      <body name="AR1" pos="0.0575 -0.1063 0.219">
        <inertial mass="0.53" pos="-0.000677 -0.044974 0" quat="0.50423 0.495734 -0.50423 0.495734" diaginertia="0.001367 0.00129329 0.000292711"/>
        <joint name="Right_Shoulder_Pitch" class="arm" axis="0 1 0" range="-3.31 1.22"/>
        <body name="AR2" pos="0 -0.047 0">
          <inertial mass="0.16" pos="0.003862 -0.037976 0" quat="0.511727 0.487991 -0.511727 0.487991" diaginertia="0.000401 0.00034538 0.00017662"/>
          <joint name="Right_Shoulder_Roll" class="arm" axis="1 0 0" range="-1.57 1.74"/>
          <body name="AR3" pos="0.00025 -0.0605 0">
            <inertial mass="1.02" pos="0 -0.085353 -9.9e-05" quat="0.707803 0.70641 0 0" diaginertia="0.012869 0.012798 0.000620953"/>
            <joint name="Right_Elbow_Pitch" class="arm" axis="0 1 0" range="-2.27 2.27"/>
            <geom name="right_upper_arm" type="capsule" size="0.03 0.06" pos="0 -0.05 0" zaxis="0 1 0"/>
            <body name="right_hand_link" pos="0 -0.1471 0">
              <inertial mass="0.327214" pos="-0.000108 -0.109573 0.000591" quat="0.706347 0.707866 0.000214913 5.22939e-05" diaginertia="0.008159 0.00813104 0.000214962"/>
              <joint name="Right_Elbow_Yaw" class="arm" axis="0 0 1" range="0 2.44"/>
              <geom name="right_forearm" type="capsule" size="0.03 0.075" pos="0 -0.13 0" zaxis="0 1 0"/>
              <site name="right_hand" pos="0 -0.22 0"/>
            </body>
          </body>
        </body>
      </body>

      <body name="Waist" pos="0.0625 0 -0.1155">
        <inertial mass="2.581" pos="0.002284 3e-06 0.007301" quat="0.983649 0.000360386 -0.180076 0.00269791" diaginertia="0.00536742 0.005299 0.00474258"/>
        <joint name="Waist" class="waist" axis="0 0 1" range="-1.57 1.57"/>

        <body name="Hip_Pitch_Left" pos="0 0.106 0">
          <inertial mass="1.021" pos="0.000534 -0.007296 -0.018083" quat="0.975141 0.2211 0.0145808 0.0017406" diaginertia="0.00180547 0.00145926 0.00125327"/>
          <joint name="Left_Hip_Pitch" class="hip_pitch" axis="0 1 0" range="-1.8 1.57"/>
          <body name="Hip_Roll_Left" pos="0 0 -0.02">
            <inertial mass="0.385" pos="0.001101 2.4e-05 -0.05375" quat="0.707081 -0.00599604 -0.00599604 0.707081" diaginertia="0.001743 0.00151729 0.000514712"/>
            <joint name="Left_Hip_Roll" class="hip_rollyaw" axis="1 0 0" range="-0.2 1.57"/>
            <body name="Hip_Yaw_Left" pos="0 0 -0.081854">
              <inertial mass="2.166" pos="-0.007233 0.000206 -0.089184" quat="0.696808 -0.033953 -0.0315708 0.715758" diaginertia="0.0257334 0.0253024 0.00259215"/>
              <joint name="Left_Hip_Yaw" class="hip_rollyaw" axis="0 0 1" range="-1 1"/>
              <geom name="left_thigh" type="capsule" size="0.05 0.05"/>
              <body name="Shank_Left" pos="-0.014 0 -0.134">
                <inertial mass="1.73" pos="-0.006012 0.000259 -0.124318" quat="0.997573 0.00144024 -0.023949 0.0653706" diaginertia="0.0346951 0.0345375 0.00185844"/>
                <joint name="Left_Knee_Pitch" class="knee" axis="0 1 0" range="0 2.34"/>
                <geom name="left_shank" type="capsule" size="0.05 0.05" pos="0 0 -0.12"/>
                <body name="Ankle_Cross_Left" pos="0 0 -0.28">
                  <inertial mass="0.073" pos="-0.003722 0 -0.007981" quat="0.443136 0.551027 0.551027 0.443136" diaginertia="2.9e-05 2.56589e-05 1.13411e-05"/>
                  <joint name="Left_Ankle_Pitch" class="ankle" axis="0 1 0" range="-0.87 0.35"/>
                  <body name="left_foot_link" pos="0 0.00025 -0.012">
                    <inertial mass="0.685" pos="-0.000249 0 -0.00914" quat="0 0.620755 0 0.784005" diaginertia="0.00269786 0.002385 0.00218714"/>
                    <joint name="Left_Ankle_Roll" class="ankle" axis="1 0 0" range="-0.44 0.44"/>
                    <geom name="left_foot" class="foot"/>
                    <site name="left_sole" pos="0.01 0 -0.03"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>

        <body name="Hip_Pitch_Right" pos="0 -0.106 0">
          <inertial mass="1.021" pos="0.000534 0.007514 -0.018082" quat="0.973446 -0.228403 0.0147148 -0.00419349" diaginertia="0.00180552 0.0014632 0.00124928"/>
          <joint name="Right_Hip_Pitch" class="hip_pitch" axis="0 1 0" range="-1.8 1.57"/>
          <body name="Hip_Roll_Right" pos="0 0 -0.02">
            <inertial mass="0.385" pos="0.001099 2.4e-05 -0.053748" quat="0.707081 -0.00599604 -0.00599604 0.707081" diaginertia="0.001743 0.00151729 0.000514712"/>
            <joint name="Right_Hip_Roll" class="hip_rollyaw" axis="1 0 0" range="-1.57 0.2"/>
            <body name="Hip_Yaw_Right" pos="0 0 -0.081854">
              <inertial mass="2.17" pos="-0.007191 -0.000149 -0.08922" quat="0.714468 -0.0315638 -0.0336391 0.698146" diaginertia="0.0257623 0.0253298 0.00259389"/>
              <joint name="Right_Hip_Yaw" class="hip_rollyaw" axis="0 0 1" range="-1 1"/>
              <geom name="right_thigh" type="capsule" size="0.05 0.05"/>
              <body name="Shank_Right" pos="-0.014 0 -0.134">
                <inertial mass="1.79" pos="-0.005741 -0.000541 -0.122602" quat="0.99926 -0.000580963 -0.023461 -0.0304754" diaginertia="0.0351717 0.0349574 0.00196589"/>
                <joint name="Right_Knee_Pitch" class="knee" axis="0 1 0" range="0 2.34"/>
                <geom name="right_shank" type="capsule" size="0.05 0.05" pos="0 0 -0.12"/>
                <body name="Ankle_Cross_Right" pos="0 0 -0.28">
                  <inertial mass="0.073" pos="-0.003722 0 -0.007981" quat="0.443136 0.551027 0.551027 0.443136" diaginertia="2.9e-05 2.56589e-05 1.13411e-05"/>
                  <joint name="Right_Ankle_Pitch" class="ankle" axis="0 1 0" range="-0.87 0.35"/>
                  <body name="right_foot_link" pos="0 -0.00025 -0.012">
                    <inertial mass="0.685" pos="-0.000248 0 -0.00914" quat="0 0.620755 0 0.784005" diaginertia="0.00269786 0.002385 0.00218714"/>
                    <joint name="Right_Ankle_Roll" class="ankle" axis="1 0 0" range="-0.44 0.44"/>
                    <geom name="right_foot" class="foot"/>
                    <site name="right_sole" pos="0.01 0 -0.03"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
  </sensor>

  <actuator>
    <motor name="AAHead_yaw" joint="AAHead_yaw" ctrlrange="-7 7"/>
    <motor name="Head_pitch" joint="Head_pitch" ctrlrange="-7 7"/>
    <motor name="Left_Shoulder_Pitch" joint="Left_Shoulder_Pitch" ctrlrange="-18 18"/>
    <motor name="Left_Shoulder_Roll" joint="Left_Shoulder_Roll" ctrlrange="-18 18"/>
    <motor name="Left_Elbow_Pitch" joint="Left_Elbow_Pitch" ctrlrange="-18 18"/>
    <motor name="Left_Elbow_Yaw" joint="Left_Elbow_Yaw" ctrlrange="-18 18"/>
    <motor name="Right_Shoulder_Pitch" joint="Right_Shoulder_Pitch" ctrlrange="-18 18"/>
    <motor name="Right_Shoulder_Roll" joint="Right_Shoulder_Roll" ctrlrange="-18 18"/>
    <motor name="Right_Elbow_Pitch" joint="Right_Elbow_Pitch" ctrlrange="-18 18"/>
    <motor name="Right_Elbow_Yaw" joint="Right_Elbow_Yaw" ctrlrange="-18 18"/>
    <motor name="Waist" joint="Waist" ctrlrange="-30 30"/>
    <motor name="Left_Hip_Pitch" joint="Left_Hip_Pitch" ctrlrange="-45 45"/>
    <motor name="Left_Hip_Roll" joint="Left_Hip_Roll" ctrlrange="-30 30"/>
    <motor name="Left_Hip_Yaw" joint="Left_Hip_Yaw" ctrlrange="-30 30"/>
    <motor name="Left_Knee_Pitch" joint="Left_Knee_Pitch" ctrlrange="-60 60"/>
    <motor name="Left_Ankle_Pitch" joint="Left_Ankle_Pitch" ctrlrange="-20 20"/>
    <motor name="Left_Ankle_Roll" joint="Left_Ankle_Roll" ctrlrange="-15 15"/>
    <motor name="Right_Hip_Pitch" joint="Right_Hip_Pitch" ctrlrange="-45 45"/>
    <motor name="Right_Hip_Roll" joint="Right_Hip_Roll" ctrlrange="-30 30"/>
    <motor name="Right_Hip_Yaw" joint="Right_Hip_Yaw" ctrlrange="-30 30"/>
    <motor name="Right_Knee_Pitch" joint="Right_Knee_Pitch" ctrlrange="-60 60"/>
    <motor name="Right_Ankle_Pitch" joint="Right_Ankle_Pitch" ctrlrange="-20 20"/>
    <motor name="Right_Ankle_Roll" joint="Right_Ankle_Roll" ctrlrange="-15 15"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0.665 1 0 0 0  0 0  0 -1.4 0 -0.4  0 1.4 0 0.4  0  -0.2 0 0 0.4 -0.2 0  -0.2 0 0 0.4 -0.2 0"/>
  </keyframe>
</mujoco>
