<!--
  Planar 3R arm of the paper's earlier work [17]: three hinges about z, link lengths
  1.0, 0.8 and 0.6 m, moving in the horizontal plane z = 0.1 m. The task is the tool
  position (x, y) only, so the arm has one degree of redundancy (r = 1), like the PA-10
  for a 6-D pose, and its configuration space is 3-D (the paper's Fig. 1).
  Gravity acts along -z, normal to the plane of motion.
-->
<mujoco model="planar3r">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <custom>
    <text name="fttestbed.task" data="xy"/>
  </custom>

  <default>
    <default class="planar3r">
      <joint type="hinge" axis="0 0 1" limited="false" damping="1.0" armature="0.05"/>
      <motor ctrllimited="true" ctrlrange="-100 100"/>
      <default class="visual">
        <geom type="capsule" contype="0" conaffinity="0" group="2" material="blue"/>
      </default>
      <default class="collision">
        <geom type="capsule" contype="1" conaffinity="0" group="3" rgba="0.8 0.3 0.3 0.3"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.55 0.58 0.62" rgb2="0.45 0.48 0.52"
             width="512" height="512"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="blue" rgba="0.2 0.35 0.7 1"/>
    <material name="dark" rgba="0.25 0.25 0.28 1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="4 4 0.05" material="floor" contype="0" conaffinity="0"/>
    <body name="base" pos="0 0 0.1" childclass="planar3r">
      <geom class="visual" type="cylinder" size="0.08 0.05" material="dark"/>
      <body name="link1">
        <joint name="joint1"/>
        <!-- uniform rods: mass 1 kg/m, I = m L^2 / 12 about the centre -->
        <inertial pos="0.5 0 0" mass="1.0" diaginertia="0.0005 0.0838 0.0838"/>
        <geom class="visual" fromto="0 0 0 1.0 0 0" size="0.05"/>
        <geom name="link1_col" class="collision" fromto="0 0 0 1.0 0 0" size="0.05"/>
        <body name="link2" pos="1.0 0 0">
          <joint name="joint2"/>
          <inertial pos="0.4 0 0" mass="0.8" diaginertia="0.0004 0.0432 0.0432"/>
          <geom class="visual" fromto="0 0 0 0.8 0 0" size="0.045"/>
          <geom name="link2_col" class="collision" fromto="0 0 0 0.8 0 0" size="0.045"/>
          <body name="link3" pos="0.8 0 0">
            <joint name="joint3"/>
            <inertial pos="0.3 0 0" mass="0.6" diaginertia="0.0003 0.0183 0.0183"/>
            <geom class="visual" fromto="0 0 0 0.6 0 0" size="0.04"/>
            <geom name="link3_col" class="collision" fromto="0 0 0 0.6 0 0" size="0.04"/>
            <site name="tool" pos="0.6 0 0" size="0.03" rgba="1 0.5 0 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="joint1" joint="joint1" class="planar3r"/>
    <motor name="joint2" joint="joint2" class="planar3r"/>
    <motor name="joint3" joint="joint3" class="planar3r"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0.3 0.9 0.9"/>
  </keyframe>
</mujoco>
