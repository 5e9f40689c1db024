<!-- ikbench iiwa14: KUKA LBR iiwa 14 R820, 7 revolute joints.
     Kinematics: the joint frames of pybullet_data's kuka_iiwa/model.urdf, which is the R820 (same
     origins, rpy written as extrinsic XYZ Euler): d1 = 0.36, d3 = 0.42, d5 = 0.40, flange 0.126 [m]
     (KUKA's data sheet of the LBR iiwa 14 R820). Joint limits: KUKA's +-170/120/170/120/170/120/175
     deg; velocity limits KUKA's 85/85/100/75/130/135/135 deg/s. Masses of pybullet_data's model.
     End effector: site "ee" at the media flange, 0.045 m past the frame of lbr_iiwa_link_7 along its z
     (0.126 m past the joint-6 axis, as KUKA's drawing gives it). -->
<mujoco model="iiwa14">
  <compiler angle="radian" autolimits="true" eulerseq="XYZ"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="5.0" armature="0.1"/>
    <geom type="capsule" size="0.06" rgba="0.95 0.5 0.1 1" contype="0" conaffinity="0" mass="0"/>
    <position kp="2000" kv="100"/>
    <default class="wrist">
      <joint damping="2.0" armature="0.05"/>
      <geom size="0.045"/>
      <position kp="500" kv="25"/>
    </default>
  </default>
  <custom>
    <numeric name="velocity_limits" data="1.4835 1.4835 1.7453 1.309 2.2689 2.3562 2.3562"/>
  </custom>
  <worldbody>
    <geom name="link0" fromto="0 0 0 0 0 0.1575" size="0.08" rgba="0.3 0.3 0.3 1"/>
    <body name="link1" pos="0 0 0.1575">
      <inertial pos="0 -0.03 0.12" mass="4" diaginertia="0.1 0.09 0.02"/>
      <joint name="joint1" range="-2.96705972839 2.96705972839"/>
      <geom fromto="0 0 0 0 0 0.2025"/>
      <body name="link2" pos="0 0 0.2025" euler="1.5707963267948966 0 3.141592653589793">
        <inertial pos="0.0003 0.059 0.042" mass="4" diaginertia="0.05 0.018 0.044"/>
        <joint name="joint2" range="-2.09439510239 2.09439510239"/>
        <geom fromto="0 0 0 0 0.2045 0"/>
        <body name="link3" pos="0 0.2045 0" euler="1.5707963267948966 0 3.141592653589793">
          <inertial pos="0 0.03 0.13" mass="3" diaginertia="0.08 0.075 0.01"/>
          <joint name="joint3" range="-2.96705972839 2.96705972839"/>
          <geom fromto="0 0 0 0 0 0.2155"/>
          <body name="link4" pos="0 0 0.2155" euler="1.5707963267948966 0 0">
            <inertial pos="0 0.067 0.034" mass="2.7" diaginertia="0.03 0.01 0.029"/>
            <joint name="joint4" range="-2.09439510239 2.09439510239"/>
            <geom fromto="0 0 0 0 0.1845 0"/>
            <body name="link5" pos="0 0.1845 0" euler="-1.5707963267948966 3.141592653589793 0" childclass="wrist">
              <inertial pos="0.0001 0.021 0.076" mass="1.7" diaginertia="0.02 0.018 0.005"/>
              <joint name="joint5" range="-2.96705972839 2.96705972839"/>
              <geom fromto="0 0 0 0 0 0.2155"/>
              <body name="link6" pos="0 0 0.2155" euler="1.5707963267948966 0 0">
                <inertial pos="0 0.0006 0.0004" mass="1.8" diaginertia="0.005 0.0036 0.0047"/>
                <joint name="joint6" range="-2.09439510239 2.09439510239"/>
                <geom fromto="0 0 0 0 0.081 0"/>
                <body name="link7" pos="0 0.081 0" euler="-1.5707963267948966 3.141592653589793 0">
                  <inertial pos="0 0 0.02" mass="0.3" diaginertia="0.001 0.001 0.001"/>
                  <joint name="joint7" range="-3.05432619099 3.05432619099"/>
                  <geom fromto="0 0 0 0 0 0.045" size="0.04" rgba="0.3 0.3 0.3 1"/>
                  <site name="ee" pos="0 0 0.045" size="0.015" rgba="1 0 0 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="joint1" joint="joint1" ctrlrange="-2.96705972839 2.96705972839"/>
    <position name="joint2" joint="joint2" ctrlrange="-2.09439510239 2.09439510239"/>
    <position name="joint3" joint="joint3" ctrlrange="-2.96705972839 2.96705972839"/>
    <position name="joint4" joint="joint4" ctrlrange="-2.09439510239 2.09439510239"/>
    <position name="joint5" joint="joint5" class="wrist" ctrlrange="-2.96705972839 2.96705972839"/>
    <position name="joint6" joint="joint6" class="wrist" ctrlrange="-2.09439510239 2.09439510239"/>
    <position name="joint7" joint="joint7" class="wrist" ctrlrange="-3.05432619099 3.05432619099"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0.6 0 -1.4 0 0.9 0" ctrl="0 0.6 0 -1.4 0 0.9 0"/>
  </keyframe>
</mujoco>
