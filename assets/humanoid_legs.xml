<mujoco model="warp_humanoid_legs">
  <compiler angle="radian"/>

  <option timestep="0.001" iterations="20" ls_iterations="10"/>

  <size nkey="1"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <worldbody>
    <geom name="floor" size="0 0 0.05" type="plane" contype="0" rgba="0.55 0.6 0.65 1"/>
    <light pos="0 0 4"/>
    <body name="pelvis" pos="0 0 0.99">
      <inertial pos="0 0 -0.02" mass="8" diaginertia="0.0730667 0.0397333 0.0866667"/>
      <joint name="pelvis" type="free"/>
      <geom size="0.1 0.15 0.07" pos="0 0 -0.02" type="box" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
      <site name="imu"/>
      <camera name="track" quat="0.707107 0.707107 0 0" pos="0 -3 0.3" mode="trackcom"/>
      <body name="torso" pos="0 0 0.05">
        <inertial pos="0 0 0.22" mass="17" diaginertia="0.471467 0.383067 0.201733"/>
        <geom size="0.1 0.16 0.18" pos="0 0 0.2" type="box" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
        <geom size="0.1" pos="0 0 0.53" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
        <body name="l_arm" pos="0 0.2 0.37">
          <inertial pos="0 0 -0.275" mass="3" diaginertia="0.077225 0.077225 0.0032"/>
          <geom size="0.035 0.275" pos="0 0 -0.275" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
        </body>
        <body name="r_arm" pos="0 -0.2 0.37">
          <inertial pos="0 0 -0.275" mass="3" diaginertia="0.077225 0.077225 0.0032"/>
          <geom size="0.035 0.275" pos="0 0 -0.275" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
        </body>
      </body>
      <body name="l_hip_yaw_link" pos="0 0.09 -0.06">
        <inertial pos="0 0 -0.03" mass="1.2" diaginertia="0.00128 0.00128 0.00128"/>
        <joint name="l_hip_yaw" range="-0.35 0.35" armature="0.03" limited="true"/>
        <geom size="0.04 0.03" pos="0 0 -0.03" type="cylinder" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
        <body name="l_hip_roll_link" pos="0 0 -0.06">
          <inertial pos="0 0 0" mass="1.5" diaginertia="0.0016 0.00205 0.00205"/>
          <joint name="l_hip_roll" range="-0.35 0.35" armature="0.03" axis="1 0 0" limited="true"/>
          <geom size="0.045 0.05" quat="0.707107 0 0.707107 0" type="cylinder" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
          <body name="l_thigh">
            <inertial pos="0 0 -0.15" mass="5.5" diaginertia="0.0799333 0.0799333 0.0132"/>
            <joint name="l_hip_pitch" range="-1.75 0.75" armature="0.03" axis="0 1 0" limited="true"/>
            <geom size="0.05 0.2" pos="0 0 -0.2" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
            <body name="l_knee_motor_crank" pos="-0.01224 0 -0.10065">
              <inertial pos="-0.012315 0 -0.01385" mass="0.08" diaginertia="1.18262e-05 1.18262e-05 5.33333e-06"/>
              <joint name="l_knee_motor" range="-0.05 2.08497" armature="0.03" axis="0 1 0" limited="true"/>
              <geom size="0.009 0.0185333" pos="-0.012315 0 -0.01385" quat="0.934694 0 0.355454 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.3 0.3 0.35 1" mass="0"/>
              <body name="l_knee_rod" pos="-0.02463 0 -0.0277">
                <inertial pos="0.000295 0 -0.15194" mass="0.04" diaginertia="0.000308145 0.000308145 6.66667e-07"/>
                <joint name="l_knee_rod_u1" range="-2.8 2.8" armature="0.0005" damping="0.02" axis="0 1 0" limited="true"/>
                <joint name="l_knee_rod_u2" range="-0.8 0.8" armature="0.0005" damping="0.02" axis="-0.999998 0 -0.00194155" limited="true"/>
                <geom size="0.006 0.15194" pos="0.000295 0 -0.15194" quat="1 0 -0.000970777 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.85 0.55 0.2 1" mass="0"/>
              </body>
            </body>
            <body name="l_shank" pos="0 0 -0.4">
              <inertial pos="0 0 -0.12" mass="3" diaginertia="0.042025 0.042025 0.00405"/>
              <joint name="l_knee_pitch" range="0 1.3963" armature="0.001" damping="0.1" axis="0 1 0" limited="true"/>
              <geom size="0.04 0.2" pos="0 0 -0.2" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
              <geom size="0.008 0.0242642" pos="-0.01814 0 -0.016115" quat="0.91218 0 0.409789 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.3 0.3 0.35 1" mass="0"/>
              <body name="l_ankle_upper_motor_crank" pos="-0.01656 -0.04067 -0.14984">
                <inertial pos="-0.01404 0 0.00877" mass="0.08" diaginertia="9.97425e-06 9.97425e-06 5.33333e-06"/>
                <joint name="l_ankle_upper_motor" range="-1.74578 0.645207" armature="0.01" axis="0 1 0" limited="true"/>
                <geom size="0.009 0.016554" pos="-0.01404 0 0.00877" quat="0.484881 0 0.87458 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.3 0.3 0.35 1" mass="0"/>
                <body name="l_ankle_upper_rod" pos="-0.02808 0 0.01754">
                  <inertial pos="-0.001435 0.005195 -0.13009" mass="0.04" diaginertia="0.000226366 0.000226366 6.66667e-07"/>
                  <joint name="l_ankle_upper_rod_u1" range="-2.8 2.8" armature="0.0005" damping="0.02" axis="0 1 0" limited="true"/>
                  <joint name="l_ankle_upper_rod_u2" range="-0.8 0.8" armature="0.0005" damping="0.02" axis="-0.999939 0 0.0110302" limited="true"/>
                  <geom size="0.006 0.130202" pos="-0.001435 0.005195 -0.13009" quat="0.999786 0.0199541 0.00551187 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.85 0.55 0.2 1" mass="0"/>
                  <geom name="l_ankle_upper_rod_box" size="0.015 0.015 0.130202" pos="-0.001435 0.005195 -0.13009" quat="0.0207014 -0.963696 -0.266199 0" type="box" contype="0" conaffinity="0" group="3" rgba="0.2 0.8 0.2 0.15" mass="0"/>
                </body>
              </body>
              <body name="l_ankle_lower_motor_crank" pos="-0.01293 0.03908 -0.25064">
                <inertial pos="-0.01498 0 0.008085" mass="0.08" diaginertia="1.03938e-05 1.03938e-05 5.33333e-06"/>
                <joint name="l_ankle_lower_motor" range="-1.68061 0.530548" armature="0.01" axis="0 1 0" limited="true"/>
                <geom size="0.009 0.0170226" pos="-0.01498 0 0.008085" quat="0.512368 0 0.858766 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.3 0.3 0.35 1" mass="0"/>
                <body name="l_ankle_lower_rod" pos="-0.02996 0 0.01617">
                  <inertial pos="-0.007115 -0.010835 -0.086425" mass="0.04" diaginertia="0.000102164 0.000102164 6.66667e-07"/>
                  <joint name="l_ankle_lower_rod_u1" range="-2.8 2.8" armature="0.0005" damping="0.02" axis="0 1 0" limited="true"/>
                  <joint name="l_ankle_lower_rod_u2" range="-0.8 0.8" armature="0.0005" damping="0.02" axis="-0.996628 0 0.0820481" limited="true"/>
                  <geom size="0.006 0.0873917" pos="-0.007115 -0.010835 -0.086425" quat="0.997231 -0.0621632 0.0408206 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.85 0.55 0.2 1" mass="0"/>
                </body>
              </body>
              <body name="l_ankle_ujoint" pos="0 0 -0.4">
                <inertial pos="0 0 0" mass="0.1" diaginertia="2.66667e-05 2.66667e-05 2.66667e-05"/>
                <joint name="l_ankle_pitch" range="-1.0472 0.1745" armature="0.001" damping="0.1" axis="0 1 0" limited="true"/>
                <body name="l_foot">
                  <inertial pos="0.04 0 -0.045" mass="1" diaginertia="0.00104167 0.00424167 0.00486667"/>
                  <joint name="l_ankle_roll" range="-0.1745 0.1745" armature="0.001" damping="0.1" axis="1 0 0" limited="true"/>
                  <geom size="0.11 0.05 0.025" pos="0.04 0 -0.045" type="box" contype="0" conaffinity="0" group="1" rgba="0.35 0.35 0.4 1" mass="0"/>
                  <geom name="l_foot_box" size="0.115 0.055 0.03" pos="0.04 0 -0.045" type="box" contype="0" conaffinity="0" group="3" rgba="0.2 0.8 0.2 0.15" mass="0"/>
                  <geom name="l_sole_toe_outer" size="0.01" pos="0.14 0.04 -0.06" conaffinity="0" rgba="0.9 0.2 0.2 1" mass="0"/>
                  <geom name="l_sole_toe_inner" size="0.01" pos="0.14 -0.04 -0.06" conaffinity="0" rgba="0.9 0.2 0.2 1" mass="0"/>
                  <geom name="l_sole_heel_outer" size="0.01" pos="-0.06 0.04 -0.06" conaffinity="0" rgba="0.9 0.2 0.2 1" mass="0"/>
                  <geom name="l_sole_heel_inner" size="0.01" pos="-0.06 -0.04 -0.06" conaffinity="0" rgba="0.9 0.2 0.2 1" mass="0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="r_hip_yaw_link" pos="0 -0.09 -0.06">
        <inertial pos="0 0 -0.03" mass="1.2" diaginertia="0.00128 0.00128 0.00128"/>
        <joint name="r_hip_yaw" range="-0.35 0.35" armature="0.03" limited="true"/>
        <geom size="0.04 0.03" pos="0 0 -0.03" type="cylinder" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
        <body name="r_hip_roll_link" pos="0 0 -0.06">
          <inertial pos="0 0 0" mass="1.5" diaginertia="0.0016 0.00205 0.00205"/>
          <joint name="r_hip_roll" range="-0.35 0.35" armature="0.03" axis="1 0 0" limited="true"/>
          <geom size="0.045 0.05" quat="0.707107 0 0.707107 0" type="cylinder" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
          <body name="r_thigh">
            <inertial pos="0 0 -0.15" mass="5.5" diaginertia="0.0799333 0.0799333 0.0132"/>
            <joint name="r_hip_pitch" range="-1.75 0.75" armature="0.03" axis="0 1 0" limited="true"/>
            <geom size="0.05 0.2" pos="0 0 -0.2" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
            <body name="r_knee_motor_crank" pos="-0.01224 0 -0.10065">
              <inertial pos="-0.012315 0 -0.01385" mass="0.08" diaginertia="1.18262e-05 1.18262e-05 5.33333e-06"/>
              <joint name="r_knee_motor" range="-0.05 2.08497" armature="0.03" axis="0 1 0" limited="true"/>
              <geom size="0.009 0.0185333" pos="-0.012315 0 -0.01385" quat="0.934694 0 0.355454 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.3 0.3 0.35 1" mass="0"/>
              <body name="r_knee_rod" pos="-0.02463 0 -0.0277">
                <inertial pos="0.000295 0 -0.15194" mass="0.04" diaginertia="0.000308145 0.000308145 6.66667e-07"/>
                <joint name="r_knee_rod_u1" range="-2.8 2.8" armature="0.0005" damping="0.02" axis="0 1 0" limited="true"/>
                <joint name="r_knee_rod_u2" range="-0.8 0.8" armature="0.0005" damping="0.02" axis="-0.999998 0 -0.00194155" limited="true"/>
                <geom size="0.006 0.15194" pos="0.000295 0 -0.15194" quat="1 0 -0.000970777 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.85 0.55 0.2 1" mass="0"/>
              </body>
            </body>
            <body name="r_shank" pos="0 0 -0.4">
              <inertial pos="0 0 -0.12" mass="3" diaginertia="0.042025 0.042025 0.00405"/>
              <joint name="r_knee_pitch" range="0 1.3963" armature="0.001" damping="0.1" axis="0 1 0" limited="true"/>
              <geom size="0.04 0.2" pos="0 0 -0.2" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1" mass="0"/>
              <geom size="0.008 0.0242642" pos="-0.01814 0 -0.016115" quat="0.91218 0 0.409789 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.3 0.3 0.35 1" mass="0"/>
              <body name="r_ankle_upper_motor_crank" pos="-0.01656 0.04067 -0.14984">
                <inertial pos="-0.01404 0 0.00877" mass="0.08" diaginertia="9.97425e-06 9.97425e-06 5.33333e-06"/>
                <joint name="r_ankle_upper_motor" range="-1.74578 0.645207" armature="0.01" axis="0 1 0" limited="true"/>
                <geom size="0.009 0.016554" pos="-0.01404 0 0.00877" quat="0.484881 0 0.87458 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.3 0.3 0.35 1" mass="0"/>
                <body name="r_ankle_upper_rod" pos="-0.02808 0 0.01754">
                  <inertial pos="-0.001435 -0.005195 -0.13009" mass="0.04" diaginertia="0.000226366 0.000226366 6.66667e-07"/>
                  <joint name="r_ankle_upper_rod_u1" range="-2.8 2.8" armature="0.0005" damping="0.02" axis="0 1 0" limited="true"/>
                  <joint name="r_ankle_upper_rod_u2" range="-0.8 0.8" armature="0.0005" damping="0.02" axis="-0.999939 0 0.0110302" limited="true"/>
                  <geom size="0.006 0.130202" pos="-0.001435 -0.005195 -0.13009" quat="0.999786 -0.0199541 0.00551187 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.85 0.55 0.2 1" mass="0"/>
                  <geom name="r_ankle_upper_rod_box" size="0.015 0.015 0.130202" pos="-0.001435 -0.005195 -0.13009" quat="0.0207014 0.963696 -0.266199 0" type="box" contype="0" conaffinity="0" group="3" rgba="0.2 0.8 0.2 0.15" mass="0"/>
                </body>
              </body>
              <body name="r_ankle_lower_motor_crank" pos="-0.01293 -0.03908 -0.25064">
                <inertial pos="-0.01498 0 0.008085" mass="0.08" diaginertia="1.03938e-05 1.03938e-05 5.33333e-06"/>
                <joint name="r_ankle_lower_motor" range="-1.68061 0.530548" armature="0.01" axis="0 1 0" limited="true"/>
                <geom size="0.009 0.0170226" pos="-0.01498 0 0.008085" quat="0.512368 0 0.858766 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.3 0.3 0.35 1" mass="0"/>
                <body name="r_ankle_lower_rod" pos="-0.02996 0 0.01617">
                  <inertial pos="-0.007115 0.010835 -0.086425" mass="0.04" diaginertia="0.000102164 0.000102164 6.66667e-07"/>
                  <joint name="r_ankle_lower_rod_u1" range="-2.8 2.8" armature="0.0005" damping="0.02" axis="0 1 0" limited="true"/>
                  <joint name="r_ankle_lower_rod_u2" range="-0.8 0.8" armature="0.0005" damping="0.02" axis="-0.996628 0 0.0820481" limited="true"/>
                  <geom size="0.006 0.0873917" pos="-0.007115 0.010835 -0.086425" quat="0.997231 0.0621632 0.0408206 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.85 0.55 0.2 1" mass="0"/>
                </body>
              </body>
              <body name="r_ankle_ujoint" pos="0 0 -0.4">
                <inertial pos="0 0 0" mass="0.1" diaginertia="2.66667e-05 2.66667e-05 2.66667e-05"/>
                <joint name="r_ankle_pitch" range="-1.0472 0.1745" armature="0.001" damping="0.1" axis="0 1 0" limited="true"/>
                <body name="r_foot">
                  <inertial pos="0.04 0 -0.045" mass="1" diaginertia="0.00104167 0.00424167 0.00486667"/>
                  <joint name="r_ankle_roll" range="-0.1745 0.1745" armature="0.001" damping="0.1" axis="1 0 0" limited="true"/>
                  <geom size="0.11 0.05 0.025" pos="0.04 0 -0.045" type="box" contype="0" conaffinity="0" group="1" rgba="0.35 0.35 0.4 1" mass="0"/>
                  <geom name="r_foot_box" size="0.115 0.055 0.03" pos="0.04 0 -0.045" type="box" contype="0" conaffinity="0" group="3" rgba="0.2 0.8 0.2 0.15" mass="0"/>
                  <geom name="r_sole_toe_outer" size="0.01" pos="0.14 -0.04 -0.06" conaffinity="0" rgba="0.9 0.2 0.2 1" mass="0"/>
                  <geom name="r_sole_toe_inner" size="0.01" pos="0.14 0.04 -0.06" conaffinity="0" rgba="0.9 0.2 0.2 1" mass="0"/>
                  <geom name="r_sole_heel_outer" size="0.01" pos="-0.06 -0.04 -0.06" conaffinity="0" rgba="0.9 0.2 0.2 1" mass="0"/>
                  <geom name="r_sole_heel_inner" size="0.01" pos="-0.06 0.04 -0.06" conaffinity="0" rgba="0.9 0.2 0.2 1" mass="0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="l_knee_loop" body1="l_knee_rod" body2="l_shank" anchor="0.00059 0 -0.30388" solref="0.004" solimp="0.99 0.999"/>
    <connect name="l_ankle_upper_loop" body1="l_ankle_upper_rod" body2="l_foot" anchor="-0.00287 0.01039 -0.26018" solref="0.004" solimp="0.99 0.999"/>
    <connect name="l_ankle_lower_loop" body1="l_ankle_lower_rod" body2="l_foot" anchor="-0.01423 -0.02167 -0.17285" solref="0.004" solimp="0.99 0.999"/>
    <connect name="r_knee_loop" body1="r_knee_rod" body2="r_shank" anchor="0.00059 0 -0.30388" solref="0.004" solimp="0.99 0.999"/>
    <connect name="r_ankle_upper_loop" body1="r_ankle_upper_rod" body2="r_foot" anchor="-0.00287 -0.01039 -0.26018" solref="0.004" solimp="0.99 0.999"/>
    <connect name="r_ankle_lower_loop" body1="r_ankle_lower_rod" body2="r_foot" anchor="-0.01423 0.02167 -0.17285" solref="0.004" solimp="0.99 0.999"/>
  </equality>

  <actuator>
    <general name="l_hip_yaw" joint="l_hip_yaw" ctrlrange="-0.35 0.35" ctrllimited="true" forcelimited="true" forcerange="-90 90" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="l_hip_roll" joint="l_hip_roll" ctrlrange="-0.35 0.35" ctrllimited="true" forcelimited="true" forcerange="-150 150" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="l_hip_pitch" joint="l_hip_pitch" ctrlrange="-1.75 0.75" ctrllimited="true" forcelimited="true" forcerange="-250 250" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="l_knee_motor" joint="l_knee_motor" ctrlrange="0 2.03497" ctrllimited="true" forcelimited="true" forcerange="-250 250" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="l_ankle_upper_motor" joint="l_ankle_upper_motor" ctrlrange="-1.69578 0.595207" ctrllimited="true" forcelimited="true" forcerange="-100 100" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="l_ankle_lower_motor" joint="l_ankle_lower_motor" ctrlrange="-1.63061 0.480548" ctrllimited="true" forcelimited="true" forcerange="-100 100" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="r_hip_yaw" joint="r_hip_yaw" ctrlrange="-0.35 0.35" ctrllimited="true" forcelimited="true" forcerange="-90 90" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="r_hip_roll" joint="r_hip_roll" ctrlrange="-0.35 0.35" ctrllimited="true" forcelimited="true" forcerange="-150 150" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="r_hip_pitch" joint="r_hip_pitch" ctrlrange="-1.75 0.75" ctrllimited="true" forcelimited="true" forcerange="-250 250" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="r_knee_motor" joint="r_knee_motor" ctrlrange="0 2.03497" ctrllimited="true" forcelimited="true" forcerange="-250 250" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="r_ankle_upper_motor" joint="r_ankle_upper_motor" ctrlrange="-1.69578 0.595207" ctrllimited="true" forcelimited="true" forcerange="-100 100" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
    <general name="r_ankle_lower_motor" joint="r_ankle_lower_motor" ctrlrange="-1.63061 0.480548" ctrllimited="true" forcelimited="true" forcerange="-100 100" input="pos" biastype="affine" gainprm="100" biasprm="0 -100 -10"/>
  </actuator>

  <keyframe>
    <key name="init" qpos="0 0 0.915054 1 0 0 0 0 0 -0.4363 1.16249 -1.15868 0 0.8727 -0.656556 0.632953 0 -0.693426 0.624946 0 -0.4363 0 0 0 -0.4363 1.16249 -1.15868 0 0.8727 -0.656556 0.632953 0 -0.693426 0.624946 0 -0.4363 0" ctrl="0 0 -0.4363 1.16249 -0.656556 -0.693426 0 0 -0.4363 1.16249 -0.656556 -0.693426"/>
  </keyframe>
</mujoco>
