<!-- ikbench gen3: Kinova Gen3, 7 revolute joints, joints 1, 3, 5 and 7 continuous (no limits).
     Kinematics: the classic DH parameters of the Kinova Gen3 user guide (7 DoF, no gripper), one body
     per DH frame, frame i from frame i-1 by Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i):
       base to frame 0: alpha = pi (so joint 1 turns about -z of the world);
       a_i = 0; alpha_1..6 = pi/2, alpha_7 = pi; theta_1 = 0, theta_2..7 = pi;
       d1 = -(0.1564 + 0.1284) = -0.2848, d2 = -(0.0054 + 0.0064) = -0.0118,
       d3 = -(0.2104 + 0.2104) = -0.4208, d4 = -(0.0064 + 0.0064) = -0.0128,
       d5 = -(0.2084 + 0.1059) = -0.3143, d6 = 0, d7 = -(0.1059 + 0.0615) = -0.1674 [m].
     Body i+1 sits at (0, 0, d_i) in body i, rotated by Rz(theta_i) Rx(alpha_i); each joint turns about its body's z.
     Joint limits: the user guide's ranges for joints 2, 4, 6 (+-128.9, +-147.8, +-120.3 deg); joints 1, 3, 5, 7
     unlimited, so the robot gives them (-pi, pi). Velocity limits: Kinova's maximum joint speeds
     (79.64 deg/s large actuators, 69.99 deg/s small). Masses: Kinova's link masses; inertias of solid cylinders.
     End effector: site "ee" at the tool interface, DH frame 7.
     Home: an elbow-bent pose (Kinova's own Home puts joint 3 at 180 deg, the end of the (-pi, pi) range).
     Geometry: collision capsules along the DH axes, 90 mm across for the large actuators' links and 70 mm
     for the wrist's (Kinova's actuator housings), a 80 mm sphere at joint 6, the base a cylinder. The pairs
     that are never in collision in 20,000 configurations inside the limits, or almost always (the short
     links between two actuators), are excluded below (robots.collision.sample_pairs).
     ikbench checks collisions with its own distance query; the simulation computes no contact forces. -->
<mujoco model="gen3">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" damping="3.0" armature="0.1"/>
    <geom type="capsule" size="0.045" rgba="0.75 0.77 0.8 1" contype="1" conaffinity="1" mass="0"/>
    <position kp="1000" kv="60"/>
    <default class="wrist">
      <joint damping="1.0" armature="0.05"/>
      <geom size="0.035"/>
      <position kp="300" kv="15"/>
    </default>
  </default>
  <custom>
    <numeric name="velocity_limits" data="1.3900 1.3900 1.3900 1.3900 1.2215 1.2215 1.2215"/>
  </custom>
  <worldbody>
    <geom name="base" type="cylinder" size="0.05 0.07" pos="0 0 0.07" rgba="0.2 0.2 0.2 1"/>
    <body name="shoulder_link" pos="0 0 0" quat="0 1 0 0">
      <inertial pos="0 0 -0.1424" mass="1.3773" diaginertia="0.01001 0.01001 0.001395"/>
      <joint name="joint_1"/>
      <geom fromto="0 0 0 0 0 -0.2848"/>
      <body name="half_arm_1_link" pos="0 0 -0.2848" quat="0.7071067811865476 0.7071067811865476 0 0">
        <inertial pos="0 0 -0.0059" mass="1.1636" diaginertia="0.0006026 0.0006026 0.001178"/>
        <joint name="joint_2" range="-2.2497294058206907 2.2497294058206907"/>
        <geom fromto="0 0 0 0 0 -0.0118"/>
        <body name="half_arm_2_link" pos="0 0 -0.0118" quat="0 0 0.7071067811865476 0.7071067811865476">
          <inertial pos="0 0 -0.2104" mass="1.1636" diaginertia="0.01776 0.01776 0.001178"/>
          <joint name="joint_3"/>
          <geom fromto="0 0 0 0 0 -0.4208"/>
          <body name="forearm_link" pos="0 0 -0.4208" quat="0 0 0.7071067811865476 0.7071067811865476">
            <inertial pos="0 0 -0.0064" mass="0.9302" diaginertia="0.0004836 0.0004836 0.0009418"/>
            <joint name="joint_4" range="-2.5795966344476193 2.5795966344476193"/>
            <geom fromto="0 0 0 0 0 -0.0128"/>
            <body name="spherical_wrist_1_link" pos="0 0 -0.0128" quat="0 0 0.7071067811865476 0.7071067811865476" childclass="wrist">
              <inertial pos="0 0 -0.15715" mass="0.6781" diaginertia="0.00579 0.00579 0.0004153"/>
              <joint name="joint_5"/>
              <geom fromto="0 0 0 0 0 -0.3143"/>
              <body name="spherical_wrist_2_link" pos="0 0 -0.3143" quat="0 0 0.7071067811865476 0.7071067811865476">
                <inertial pos="0 0 0.0" mass="0.6781" diaginertia="0.00025 0.00025 0.0004153"/>
                <joint name="joint_6" range="-2.0996310901491784 2.0996310901491784"/>
                <geom type="sphere" size="0.04"/>
                <body name="bracelet_link" pos="0 0 0.0" quat="0 0 0.7071067811865476 0.7071067811865476">
                  <inertial pos="0 0 -0.0837" mass="0.5006" diaginertia="0.001322 0.001322 0.0003066"/>
                  <joint name="joint_7"/>
                  <geom fromto="0 0 0 0 0 -0.1674"/>
                  <site name="ee" pos="0 0 -0.1674" quat="0 0 1 0" size="0.015" rgba="1 0 0 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- Never in collision within the limits (robots.collision.sample_pairs, 20,000 configurations) -->
    <exclude body1="forearm_link" body2="bracelet_link"/>
    <exclude body1="forearm_link" body2="spherical_wrist_2_link"/>
    <exclude body1="half_arm_1_link" body2="forearm_link"/>
    <exclude body1="half_arm_1_link" body2="spherical_wrist_1_link"/>
    <exclude body1="half_arm_1_link" body2="spherical_wrist_2_link"/>
    <exclude body1="half_arm_2_link" body2="spherical_wrist_2_link"/>
    <exclude body1="shoulder_link" body2="forearm_link"/>
    <exclude body1="world" body2="forearm_link"/>
    <exclude body1="world" body2="half_arm_1_link"/>
    <exclude body1="world" body2="half_arm_2_link"/>
    <!-- Almost always in collision: links that meet at a joint through a short link between them -->
    <exclude body1="half_arm_2_link" body2="spherical_wrist_1_link"/>
    <exclude body1="shoulder_link" body2="half_arm_2_link"/>
    <exclude body1="spherical_wrist_1_link" body2="bracelet_link"/>
  </contact>
  <actuator>
    <position name="joint_1" joint="joint_1" ctrlrange="-3.14159265358979 3.14159265358979"/>
    <position name="joint_2" joint="joint_2" ctrlrange="-2.2497294058206907 2.2497294058206907"/>
    <position name="joint_3" joint="joint_3" ctrlrange="-3.14159265358979 3.14159265358979"/>
    <position name="joint_4" joint="joint_4" ctrlrange="-2.5795966344476193 2.5795966344476193"/>
    <position name="joint_5" joint="joint_5" class="wrist" ctrlrange="-3.14159265358979 3.14159265358979"/>
    <position name="joint_6" joint="joint_6" class="wrist" ctrlrange="-2.0996310901491784 2.0996310901491784"/>
    <position name="joint_7" joint="joint_7" class="wrist" ctrlrange="-3.14159265358979 3.14159265358979"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0.3 0 1.5 0 1.0 0" ctrl="0 0.3 0 1.5 0 1.0 0"/>
  </keyframe>
</mujoco>
