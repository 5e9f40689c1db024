<!-- ikbench panda: Franka Emika Panda, 7 revolute joints.
     Kinematics: Franka's published (Craig) DH parameters, written as the joint frames of
     pybullet_data's franka_panda/panda.urdf (same origins, rpy written as extrinsic XYZ Euler):
       d1 = 0.333, d3 = 0.316, a4 = 0.0825, a5 = -0.0825, d5 = 0.384, a7 = 0.088, flange 0.107 [m].
     Joint limits: Franka's official limits (FCI documentation). Masses and centres of mass from
     Franka's identified dynamics; inertias rounded.
     End effector: site "ee" at the flange, 0.107 m past joint 7 along its axis (the frame of
     panda_link8 in the URDF; no hand). -->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true" eulerseq="XYZ"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="5.0" armature="0.1"/>
    <geom type="capsule" size="0.05" rgba="0.92 0.92 0.92 1" contype="0" conaffinity="0" mass="0"/>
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
    <geom name="link0" fromto="0 0 0 0 0 0.2" size="0.06" rgba="0.25 0.25 0.25 1"/>
    <body name="link1" pos="0 0 0.333">
      <inertial pos="0.003875 0.002081 -0.1750" mass="4.970684" diaginertia="0.7034 0.7071 0.0091"/>
      <joint name="joint1" range="-2.8973 2.8973"/>
      <geom fromto="0 0 -0.13 0 0 0"/>
      <body name="link2" pos="0 0 0" euler="-1.5707963267948966 0 0">
        <inertial pos="-0.003141 -0.02872 0.003495" mass="0.646926" diaginertia="0.0073 0.0280 0.0259"/>
        <joint name="joint2" range="-1.7628 1.7628"/>
        <geom fromto="0 0 0 0 -0.316 0"/>
        <body name="link3" pos="0 -0.316 0" euler="1.5707963267948966 0 0">
          <inertial pos="0.027518 0.039252 -0.066502" mass="3.228604" diaginertia="0.0372 0.0361 0.0108"/>
          <joint name="joint3" range="-2.8973 2.8973"/>
          <geom fromto="0 0 -0.1 0.0825 0 0"/>
          <body name="link4" pos="0.0825 0 0" euler="1.5707963267948966 0 0">
            <inertial pos="-0.05317 0.104419 0.027454" mass="3.587895" diaginertia="0.0259 0.0195 0.0283"/>
            <joint name="joint4" range="-3.0718 -0.0698"/>
            <geom fromto="0 0 0 -0.0825 0.384 0"/>
            <body name="link5" pos="-0.0825 0.384 0" euler="-1.5707963267948966 0 0" childclass="wrist">
              <inertial pos="-0.011953 0.041065 -0.038437" mass="1.225946" diaginertia="0.0355 0.0294 0.0086"/>
              <joint name="joint5" range="-2.8973 2.8973"/>
              <geom fromto="0 0 -0.2 0 0 0"/>
              <body name="link6" pos="0 0 0" euler="1.5707963267948966 0 0">
                <inertial pos="0.060149 -0.014117 -0.010517" mass="1.666555" diaginertia="0.0020 0.0043 0.0054"/>
                <joint name="joint6" range="-0.0175 3.7525"/>
                <geom fromto="0 0 0 0.088 0 0"/>
                <body name="link7" pos="0.088 0 0" euler="1.5707963267948966 0 0">
                  <inertial pos="0.010517 -0.004252 0.061597" mass="0.735522" diaginertia="0.0125 0.0100 0.0048"/>
                  <joint name="joint7" range="-2.8973 2.8973"/>
                  <geom fromto="0 0 -0.02 0 0 0.107" size="0.035" rgba="0.3 0.3 0.3 1"/>
                  <site name="ee" pos="0 0 0.107" size="0.015" rgba="1 0 0 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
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
