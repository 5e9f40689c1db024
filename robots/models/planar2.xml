<!-- ikbench planar2: the textbook 2-link planar arm, link lengths 1.0 m and 0.8 m.
     Hinges about world z; the arm moves in the horizontal plane, so gravity does not load it.
     End effector: site "ee" at the tip of link 2.
     Geometry: the links are capsules 70 mm across in the arm's plane (collision geometry too); link 2
     never reaches the base within the limits.
     ikbench checks collisions with its own distance query; the simulation computes no contact forces. -->
<mujoco model="planar2">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" damping="2.0" armature="0.05"/>
    <geom type="capsule" size="0.035" rgba="0.35 0.55 0.85 1" density="1000" contype="1" conaffinity="1"/>
    <position kp="400" kv="40"/>
  </default>
  <custom>
    <numeric name="velocity_limits" data="3.14159265358979 3.14159265358979"/>
  </custom>
  <worldbody>
    <geom name="base" type="cylinder" size="0.08 0.03" pos="0 0 -0.03" rgba="0.2 0.2 0.2 1"/>
    <body name="link1" pos="0 0 0">
      <joint name="joint1" range="-3.14159265358979 3.14159265358979"/>
      <geom name="link1" fromto="0 0 0 1.0 0 0"/>
      <body name="link2" pos="1.0 0 0">
        <joint name="joint2" range="-3.05 3.05"/>
        <geom name="link2" fromto="0 0 0 0.8 0 0" rgba="0.85 0.55 0.35 1"/>
        <site name="ee" pos="0.8 0 0" size="0.02" rgba="1 0 0 1"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- Never in collision within the limits (robots.collision.sample_pairs, 20,000 configurations) -->
    <exclude body1="world" body2="link2"/>
  </contact>
  <actuator>
    <position name="act1" joint="joint1" ctrlrange="-3.14159265358979 3.14159265358979"/>
    <position name="act2" joint="joint2" ctrlrange="-3.05 3.05"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0.5 1.0" ctrl="0.5 1.0"/>
  </keyframe>
</mujoco>
