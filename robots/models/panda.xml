<!-- ikbench panda: Franka Emika Panda, 7 revolute joints.
     Kinematics: Franka's published (Craig) DH parameters, written as the joint frames of
     pybullet_data's franka_panda/panda.urdf (same origins, rpy written as extrinsic XYZ Euler):
       d1 = 0.333, d3 = 0.316, a4 = 0.0825, a5 = -0.0825, d5 = 0.384, a7 = 0.088, flange 0.107 [m].
     Joint limits: Franka's official limits (FCI documentation). Masses and centres of mass from
     Franka's identified dynamics; inertias rounded.
     End effector: site "ee" at the flange, 0.107 m past joint 7 along its axis (the frame of
     panda_link8 in the URDF; no hand).
     Geometry: collision capsules fitted to Franka's published collision meshes (franka_description's
     meshes/collision/link*.stl, in the same link frames): each link's vertices assigned to the nearest of
     one or two axes of the link (its joint axis, the housing of the next joint), a capsule per axis with
     the 98th percentile of the vertices' distance as radius (robots.collision.fit_capsule); link 7 ends at
     the flange. The pairs that are never in collision in 20,000 configurations inside the limits are
     excluded below, as an SRDF's disabled collisions (robots.collision.sample_pairs).
     ikbench checks collisions with its own distance query; the simulation computes no contact forces. -->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true" eulerseq="XYZ"/>
  <option timestep="0.002" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" damping="5.0" armature="0.1"/>
    <geom type="capsule" size="0.05" rgba="0.92 0.92 0.92 1" contype="1" conaffinity="1" mass="0"/>
    <position kp="2000" kv="100"/>
    <default class="wrist">
      <joint damping="2.0" armature="0.05"/>
      <geom size="0.04"/>
      <position kp="500" kv="25"/>
    </default>
  </default>
  <custom>
    <numeric name="velocity_limits" data="2.175 2.175 2.175 2.175 2.61 2.61 2.61"/>
  </custom>
  <worldbody>
    <geom name="link0" fromto="0 0 0.066 0 0 0.074" size="0.095" rgba="0.25 0.25 0.25 1"/>
    <geom name="link0_rear" fromto="-0.098 0 0.034 0.016 0 0.034" size="0.08" rgba="0.25 0.25 0.25 1"/>
    <body name="link1" pos="0 0 0.333">
      <inertial pos="0.003875 0.002081 -0.1750" mass="4.970684" diaginertia="0.7034 0.7071 0.0091"/>
      <joint name="joint1" range="-2.8973 2.8973"/>
      <geom name="link1" fromto="0 0 -0.153 0 0 0.016" size="0.056"/>
      <geom name="link1_j2" type="sphere" pos="0 -0.095 0.017" size="0.054"/>
      <body name="link2" pos="0 0 0" euler="-1.5707963267948966 0 0">
        <inertial pos="-0.003141 -0.02872 0.003495" mass="0.646926" diaginertia="0.0073 0.0280 0.0259"/>
        <joint name="joint2" range="-1.7628 1.7628"/>
        <geom name="link2" fromto="0 -0.155 0 0 0.016 0" size="0.055"/>
        <geom name="link2_j2" type="sphere" pos="0 0.018 0.095" size="0.055"/>
        <body name="link3" pos="0 -0.316 0" euler="1.5707963267948966 0 0">
          <inertial pos="0.027518 0.039252 -0.066502" mass="3.228604" diaginertia="0.0372 0.0361 0.0108"/>
          <joint name="joint3" range="-2.8973 2.8973"/>
          <geom name="link3" fromto="0 0 -0.082 0 0 0.007" size="0.055"/>
          <geom name="link3_j4" fromto="0.089 0.038 0.009 0.089 0.074 0.009" size="0.053"/>
          <body name="link4" pos="0.0825 0 0" euler="1.5707963267948966 0 0">
            <inertial pos="-0.05317 0.104419 0.027454" mass="3.587895" diaginertia="0.0259 0.0195 0.0283"/>
            <joint name="joint4" range="-3.0718 -0.0698"/>
            <geom name="link4" fromto="0.007 -0.009 0.038 0.007 -0.009 0.073" size="0.054"/>
            <geom name="link4_j5" fromto="-0.083 -0.006 0 -0.083 0.085 0" size="0.056"/>
            <body name="link5" pos="-0.0825 0.384 0" euler="-1.5707963267948966 0 0" childclass="wrist">
              <inertial pos="-0.011953 0.041065 -0.038437" mass="1.225946" diaginertia="0.0355 0.0294 0.0086"/>
              <joint name="joint5" range="-2.8973 2.8973"/>
              <geom name="link5" fromto="0 -0.01 -0.222 0 -0.01 -0.07" size="0.062"/>
              <geom name="link5_rib" fromto="0 0.088 -0.222 0 0.088 0.015" size="0.052"/>
              <body name="link6" pos="0 0 0" euler="1.5707963267948966 0 0">
                <inertial pos="0.060149 -0.014117 -0.010517" mass="1.666555" diaginertia="0.0020 0.0043 0.0054"/>
                <joint name="joint6" range="-0.0175 3.7525"/>
                <geom name="link6" type="sphere" pos="0.004 -0.004 0.021" size="0.05"/>
                <geom name="link6_j7" fromto="0.008 0.015 0 0.077 0.015 0" size="0.079"/>
                <body name="link7" pos="0.088 0 0" euler="1.5707963267948966 0 0">
                  <inertial pos="0.010517 -0.004252 0.061597" mass="0.735522" diaginertia="0.0125 0.0100 0.0048"/>
                  <joint name="joint7" range="-2.8973 2.8973"/>
                  <geom name="link7" fromto="0 0 0.04 0 0 0.085" size="0.045" rgba="0.3 0.3 0.3 1"/>
                  <site name="ee" pos="0 0 0.107" size="0.015" rgba="1 0 0 1"/>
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
    <exclude body1="link2" body2="link4"/>
    <exclude body1="link3" body2="link5"/>
    <exclude body1="link3" body2="link6"/>
    <exclude body1="link3" body2="link7"/>
    <exclude body1="link4" body2="link6"/>
    <exclude body1="link4" body2="link7"/>
    <exclude body1="world" body2="link2"/>
    <exclude body1="world" body2="link3"/>
    <exclude body1="world" body2="link4"/>
  </contact>
  <actuator>
    <position name="joint1" joint="joint1" ctrlrange="-2.8973 2.8973"/>
    <position name="joint2" joint="joint2" ctrlrange="-1.7628 1.7628"/>
    <position name="joint3" joint="joint3" ctrlrange="-2.8973 2.8973"/>
    <position name="joint4" joint="joint4" ctrlrange="-3.0718 -0.0698"/>
    <position name="joint5" joint="joint5" class="wrist" ctrlrange="-2.8973 2.8973"/>
    <position name="joint6" joint="joint6" class="wrist" ctrlrange="-0.0175 3.7525"/>
    <position name="joint7" joint="joint7" class="wrist" ctrlrange="-2.8973 2.8973"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 -0.785398 0 -2.356194 0 1.570796 0.785398" ctrl="0 -0.785398 0 -2.356194 0 1.570796 0.785398"/>
  </keyframe>
</mujoco>
