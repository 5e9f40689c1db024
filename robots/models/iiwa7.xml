<!-- ikbench iiwa7: KUKA LBR iiwa 7 R800, 7 revolute joints.
     Kinematics: KUKA's published lengths of the R800, d1 = 0.34, d3 = 0.40, d5 = 0.40 m, and the
     flange 0.126 m past the joint-6 axis (the lengths of KUKA's iiwa_stack iiwa7 description: link
     frames at 0.15 + 0.19, 0.21 + 0.19, 0.21 + 0.19, 0.081 + 0.045 m), on the joint frames of
     iiwa14.xml (pybullet_data's kuka_iiwa/model.urdf, the R820, whose lengths are 0.36, 0.42, 0.40).
     Joint limits: KUKA's +-170/120/170/120/170/120/175 deg; velocity limits KUKA's
     98/98/100/130/140/180/180 deg/s. Masses: pybullet_data's iiwa's, which only the dynamic sim uses.
     End effector: site "ee" at the media flange, 0.045 m past the frame of lbr_iiwa_link_7 along its z
     (0.126 m past the joint-6 axis, as KUKA's drawing gives it).
     Geometry: collision capsules fitted to the link meshes of pybullet_data's kuka_iiwa (meshes/link_*.stl,
     in the same link frames, the R820's): each link's vertices assigned to the nearest of its joint axis
     and the next joint's housing, a capsule per axis with the 98th percentile of the vertices' distance as radius
     (robots.collision.fit_capsule). The pairs that are never in collision in 20,000 configurations inside
     the limits are excluded below, as an SRDF's disabled collisions (robots.collision.sample_pairs).
     ikbench checks collisions with its own distance query; the simulation computes no contact forces.
     Each capsule is scaled along its link by the R800's length over the R820's (0.19 / 0.2155 m on
     links 3 and 5); the excluded pairs were sampled again on this model. -->
<mujoco model="iiwa7">
  <compiler angle="radian" autolimits="true" eulerseq="XYZ"/>
  <option timestep="0.002" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" damping="5.0" armature="0.1"/>
    <geom type="capsule" size="0.06" rgba="0.95 0.5 0.1 1" contype="1" conaffinity="1" mass="0"/>
    <position kp="2000" kv="100"/>
    <default class="wrist">
      <joint damping="2.0" armature="0.05"/>
      <geom size="0.045"/>
      <position kp="500" kv="25"/>
    </default>
  </default>
  <custom>
    <numeric name="velocity_limits" data="1.7104 1.7104 1.7453 2.2689 2.4435 3.1416 3.1416"/>
  </custom>
  <worldbody>
    <geom name="link0" fromto="-0.01 0 0.05714 -0.01 0 0.09524" size="0.11" rgba="0.3 0.3 0.3 1"/>
    <body name="link1" pos="0 0 0.15">
      <inertial pos="0 -0.03 0.12" mass="4" diaginertia="0.1 0.09 0.02"/>
      <joint name="joint1" range="-2.96705972839 2.96705972839"/>
      <geom name="link1" fromto="0 -0.034 0.05067 0 -0.034 0.2102" size="0.091"/>
      <geom name="link1_j1" fromto="0 -0.036 0.04128 0 0.019 0.04128" size="0.095"/>
      <body name="link2" pos="0 0 0.19" euler="1.5707963267948966 0 3.141592653589793">
        <inertial pos="0.0003 0.059 0.042" mass="4" diaginertia="0.05 0.018 0.044"/>
        <joint name="joint2" range="-2.09439510239 2.09439510239"/>
        <geom name="link2" fromto="0 -0.0267 0.011 0 0.1489 0.011" size="0.085"/>
        <geom name="link2_j2" fromto="0.001 0.005134 0.05 0.001 0.005134 0.072" size="0.086"/>
        <body name="link3" pos="0 0.21 0" euler="1.5707963267948966 0 3.141592653589793">
          <inertial pos="0 0.03 0.13" mass="3" diaginertia="0.08 0.075 0.01"/>
          <joint name="joint3" range="-2.96705972839 2.96705972839"/>
          <geom name="link3" fromto="0 0.026 0.04497 0 0.026 0.1957" size="0.087"/>
          <geom name="link3_j3" fromto="0 -0.018 0.02557 0 0.024 0.02557" size="0.071"/>
          <body name="link4" pos="0 0 0.19" euler="1.5707963267948966 0 0">
            <inertial pos="0 0.067 0.034" mass="2.7" diaginertia="0.03 0.01 0.029"/>
            <joint name="joint4" range="-2.09439510239 2.09439510239"/>
            <geom name="link4" fromto="0 -0.01366 0.012 0 0.1468 0.012" size="0.079"/>
            <geom name="link4_j4" fromto="0 0.01252 0.042 0 0.01252 0.062" size="0.075"/>
            <body name="link5" pos="0 0.21 0" euler="-1.5707963267948966 3.141592653589793 0" childclass="wrist">
              <inertial pos="0.0001 0.021 0.076" mass="1.7" diaginertia="0.02 0.018 0.005"/>
              <joint name="joint5" range="-2.96705972839 2.96705972839"/>
              <geom name="link5" fromto="0 0.02 0.03968 0 0.02 0.1869" size="0.079"/>
              <geom name="link5_j5" fromto="0 -0.018 0.02116 0 0.018 0.02116" size="0.071"/>
              <body name="link6" pos="0 0 0.19" euler="1.5707963267948966 0 0">
                <inertial pos="0 0.0006 0.0004" mass="1.8" diaginertia="0.005 0.0036 0.0047"/>
                <joint name="joint6" range="-2.09439510239 2.09439510239"/>
                <geom name="link6" fromto="0 -0.04 0.002 0 0.034 0.002" size="0.066"/>
                <geom name="link6_j6" fromto="0 -0.002 -0.025 0 -0.002 0.021" size="0.066"/>
                <body name="link7" pos="0 0.081 0" euler="-1.5707963267948966 3.141592653589793 0">
                  <inertial pos="0 0 0.02" mass="0.3" diaginertia="0.001 0.001 0.001"/>
                  <joint name="joint7" range="-3.05432619099 3.05432619099"/>
                  <geom name="link7" type="sphere" pos="0 0 0.018" size="0.052" rgba="0.3 0.3 0.3 1"/>
                  <site name="ee" pos="0 0 0.045" size="0.015" rgba="1 0 0 1"/>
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
    <exclude body1="link1" body2="link3"/>
    <exclude body1="link1" body2="link4"/>
    <exclude body1="link1" body2="link5"/>
    <exclude body1="link1" body2="link6"/>
    <exclude body1="link1" body2="link7"/>
    <exclude body1="link2" body2="link4"/>
    <exclude body1="link2" body2="link5"/>
    <exclude body1="link2" body2="link6"/>
    <exclude body1="link2" body2="link7"/>
    <exclude body1="link3" body2="link5"/>
    <exclude body1="link3" body2="link6"/>
    <exclude body1="link3" body2="link7"/>
    <exclude body1="link4" body2="link6"/>
    <exclude body1="link4" body2="link7"/>
    <exclude body1="world" body2="link2"/>
    <exclude body1="world" body2="link3"/>
    <exclude body1="world" body2="link4"/>
    <!-- Almost always in collision: links that meet at a joint through a short link between them -->
    <exclude body1="link5" body2="link7"/>
  </contact>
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
