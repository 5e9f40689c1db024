<!-- ikbench ur5e: Universal Robots UR5e, 6 revolute joints.
     Kinematics: UR's published standard DH parameters, one body per DH frame, zero joint offsets:
       d1 = 0.1625, a2 = -0.425, a3 = -0.3922, d4 = 0.1333, d5 = 0.0997, d6 = 0.0996 [m],
       alpha1 = pi/2, alpha4 = pi/2, alpha5 = -pi/2 [rad].
     Body i+1 sits at (a_i, 0, d_i) in body i, rotated by Rx(alpha_i); each joint turns about its body's z.
     Joint limits +-2 pi (elbow +-pi); link masses from UR's published dynamics parameters.
     End effector: site "ee" at the tool flange (d6 past wrist 3, DH frame 6).
     Geometry: collision capsules fitted to UR's published UR5e dimensions (technical drawing): base
     149 mm across; joint housings 120 mm across (shoulder, elbow), 90 mm (wrists); the upper arm tube
     (100 mm) 138 mm along the joint-2 axis from the base's plane (the shoulder offset), the forearm tube
     (76 mm) 7 mm (the elbow offset of 131 mm back), wrist 1 reaching d4. The pairs that are never in
     collision in 20,000 configurations inside the limits are excluded below, as an SRDF's disabled
     collisions (robots.collision.sample_pairs).
     ikbench checks collisions with its own distance query; the simulation computes no contact forces. -->
<mujoco model="ur5e">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" damping="5.0" armature="0.1"/>
    <geom type="capsule" size="0.045" rgba="0.65 0.7 0.75 1" contype="1" conaffinity="1" mass="0"/>
    <position kp="2000" kv="100"/>
    <default class="wrist">
      <joint damping="2.0" armature="0.05"/>
      <geom size="0.035"/>
      <position kp="500" kv="25"/>
    </default>
  </default>
  <custom>
    <numeric name="velocity_limits" data="3.14159265358979 3.14159265358979 3.14159265358979 3.14159265358979 3.14159265358979 3.14159265358979"/>
  </custom>
  <worldbody>
    <geom name="base" type="cylinder" size="0.075 0.04" pos="0 0 0.04" rgba="0.2 0.2 0.2 1"/>
    <body name="shoulder_link" pos="0 0 0">
      <inertial pos="0 -0.02561 0.1625" mass="3.761" diaginertia="0.0103 0.0103 0.0067"/>
      <joint name="shoulder_pan" range="-6.28318530717959 6.28318530717959"/>
      <geom name="shoulder" fromto="0 0 0.09 0 0 0.1625" size="0.06"/>
      <body name="upper_arm_link" pos="0 0 0.1625" quat="0.7071067811865476 0.7071067811865476 0 0">
        <inertial pos="-0.2125 0 0.138" mass="8.058" diaginertia="0.0151 0.1337 0.1337"/>
        <joint name="shoulder_lift" range="-6.28318530717959 6.28318530717959"/>
        <geom name="shoulder_lift" fromto="0 0 0.06 0 0 0.18" size="0.06"/>
        <geom name="upper_arm" fromto="-0.05 0 0.138 -0.375 0 0.138" size="0.05"/>
        <body name="forearm_link" pos="-0.425 0 0">
          <inertial pos="-0.2422 0 0.0075" mass="2.846" diaginertia="0.0041 0.0312 0.0312"/>
          <joint name="elbow" range="-3.14159265358979 3.14159265358979"/>
          <geom name="elbow" fromto="0 0 -0.02 0 0 0.13" size="0.055"/>
          <geom name="forearm" fromto="-0.05 0 0.007 -0.35 0 0.007" size="0.038"/>
          <body name="wrist_1_link" pos="-0.3922 0 0" childclass="wrist">
            <inertial pos="0 -0.01634 -0.0018" mass="1.37" diaginertia="0.0021 0.0020 0.0013"/>
            <joint name="wrist_1"  range="-6.28318530717959 6.28318530717959"/>
            <geom name="wrist_1" fromto="0 0 0 0 0 0.09" size="0.045"/>
            <body name="wrist_2_link" pos="0 0 0.1333" quat="0.7071067811865476 0.7071067811865476 0 0">
              <inertial pos="0 0.01634 -0.0018" mass="1.3" diaginertia="0.0020 0.0019 0.0012"/>
              <joint name="wrist_2" range="-6.28318530717959 6.28318530717959"/>
              <geom name="wrist_2" fromto="0 0 0 0 0 0.07" size="0.045"/>
              <body name="wrist_3_link" pos="0 0 0.0997" quat="0.7071067811865476 -0.7071067811865476 0 0">
                <inertial pos="0 0 -0.001159" mass="0.365" diaginertia="0.0002 0.0002 0.0002"/>
                <joint name="wrist_3" range="-6.28318530717959 6.28318530717959"/>
                <geom name="wrist_3" fromto="0 0 -0.02 0 0 0.08" size="0.04" rgba="0.3 0.3 0.35 1"/>
                <site name="ee" pos="0 0 0.0996" size="0.015" rgba="1 0 0 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- Never in collision within the limits (robots.collision.sample_pairs, 20,000 configurations) -->
    <exclude body1="forearm_link" body2="wrist_2_link"/>
    <exclude body1="shoulder_link" body2="wrist_2_link"/>
    <exclude body1="world" body2="upper_arm_link"/>
    <exclude body1="world" body2="wrist_2_link"/>
    <exclude body1="wrist_1_link" body2="wrist_3_link"/>
  </contact>
  <actuator>
    <position name="shoulder_pan" joint="shoulder_pan" ctrlrange="-6.28318530717959 6.28318530717959"/>
    <position name="shoulder_lift" joint="shoulder_lift" ctrlrange="-6.28318530717959 6.28318530717959"/>
    <position name="elbow" joint="elbow" ctrlrange="-3.14159265358979 3.14159265358979"/>
    <position name="wrist_1" joint="wrist_1" class="wrist" ctrlrange="-6.28318530717959 6.28318530717959"/>
    <position name="wrist_2" joint="wrist_2" class="wrist" ctrlrange="-6.28318530717959 6.28318530717959"/>
    <position name="wrist_3" joint="wrist_3" class="wrist" ctrlrange="-6.28318530717959 6.28318530717959"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 -1.5708 1.5708 -1.5708 -1.5708 0" ctrl="0 -1.5708 1.5708 -1.5708 -1.5708 0"/>
  </keyframe>
</mujoco>
