<!-- ikbench scara: a 4-axis SCARA (RRPR), position and yaw.
     Link lengths and ranges of an Epson LS6-B602S (Epson's specification): arm 1 0.325 m, arm 2 0.275 m;
     joint 1 +-132 deg, joint 2 +-150 deg, joint 3 (the quill) a 0.2 m stroke downwards, joint 4 +-360 deg.
     This project's choices: the height of arm 1 (0.4 m above the base), the tool 0.1 m below the quill's
     top at stroke 0, velocity limits, masses and inertias (solid links).
     Joints 1, 2 and 4 turn about world z, joint 3 slides along -z: the tool stays vertical, so the task is
     position and yaw, the Jacobian rows (0, 1, 2, 5) (custom numeric "task_rows").
     End effector: site "ee" at the tool tip, its z axis pointing down.
     Geometry: the column, the arms, the quill and the tool as capsules and cylinders (collision geometry
     too); arm 2 can never meet the column within the limits.
     ikbench checks collisions with its own distance query; the simulation computes no contact forces. -->
<mujoco model="scara">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" damping="3.0" armature="0.05"/>
    <geom type="capsule" size="0.04" rgba="0.9 0.9 0.92 1" contype="1" conaffinity="1" mass="0"/>
    <position kp="800" kv="50"/>
    <default class="quill">
      <joint type="slide" axis="0 0 -1" damping="20" armature="0.5"/>
      <geom size="0.015" rgba="0.6 0.6 0.65 1"/>
      <position kp="3000" kv="200"/>
    </default>
  </default>
  <custom>
    <numeric name="velocity_limits" data="3.0 3.0 1.0 6.0"/>
    <numeric name="task_rows" data="0 1 2 5"/>
  </custom>
  <worldbody>
    <geom name="base" type="cylinder" size="0.09 0.2" pos="0 0 0.2" rgba="0.2 0.2 0.2 1"/>
    <body name="arm1" pos="0 0 0.4">
      <inertial pos="0.1625 0 0" mass="4.0" diaginertia="0.005 0.04 0.04"/>
      <joint name="joint1" range="-2.303834612632515 2.303834612632515"/>
      <geom fromto="0 0 0 0.325 0 0" size="0.05"/>
      <body name="arm2" pos="0.325 0 0">
        <inertial pos="0.1375 0 0" mass="3.0" diaginertia="0.003 0.02 0.02"/>
        <joint name="joint2" range="-2.6179938779914944 2.6179938779914944"/>
        <geom fromto="0 0 0 0.275 0 0"/>
        <body name="quill" pos="0.275 0 0">
          <inertial pos="0 0 0" mass="1.0" diaginertia="0.004 0.004 0.0002"/>
          <joint name="joint3" class="quill" range="0 0.2"/>
          <geom class="quill" fromto="0 0 0.15 0 0 -0.1"/>
          <body name="tool" pos="0 0 -0.1">
            <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
            <joint name="joint4" range="-6.283185307179586 6.283185307179586"/>
            <geom type="cylinder" size="0.03 0.01" rgba="0.3 0.3 0.35 1"/>
            <site name="ee" pos="0 0 -0.01" quat="0 1 0 0" size="0.015" rgba="1 0 0 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- Never in collision within the limits (robots.collision.sample_pairs, 20,000 configurations) -->
    <exclude body1="arm1" body2="quill"/>
    <exclude body1="arm1" body2="tool"/>
    <exclude body1="arm2" body2="tool"/>
    <exclude body1="world" body2="arm2"/>
    <exclude body1="world" body2="quill"/>
    <exclude body1="world" body2="tool"/>
  </contact>
  <actuator>
    <position name="joint1" joint="joint1" ctrlrange="-2.303834612632515 2.303834612632515"/>
    <position name="joint2" joint="joint2" ctrlrange="-2.6179938779914944 2.6179938779914944"/>
    <position name="joint3" joint="joint3" class="quill" ctrlrange="0 0.2"/>
    <position name="joint4" joint="joint4" ctrlrange="-6.283185307179586 6.283185307179586"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 1.2 0.1 0" ctrl="0 1.2 0.1 0"/>
  </keyframe>
</mujoco>
