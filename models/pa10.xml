<!--
  Mitsubishi Heavy Industries PA-10 (PA10-7C), 7-DOF redundant arm, as used in
  "Failure-Tolerant Path Planning for the PA-10 Robot Operating Amongst Obstacles".

  Kinematics (MHI data, as in Choreonoid's PA10 model): hinge axes z, y, z, y, z, y, z;
  zero configuration = arm straight up; base -> shoulder (joint-2 axis) 0.315 m,
  shoulder -> elbow (joint-4 axis) 0.45 m, elbow -> wrist (joint-6 axis) 0.50 m.
  Axes 1-3 meet at the shoulder point, axes 5-7 at the wrist centre.
  The tool site is 0.30 m from the wrist centre along the joint-7 axis (the paper:
  "end-effector offset from the wrist link is set at 0.3 m"); the tool frame is the
  joint-7 frame (z = joint-7 axis).

  Collision geometry (class "collision"): capsules sized like the real arm, radii
  base 0.10, link1 0.09, link2 0.08, link3 0.07, link4 0.065, link5 0.06, link6 0.05,
  link7 flange 0.04, tool 0.02 m (estimated from MHI outline drawings, rounded up).
  Robot geoms collide with obstacles only (contype 1, conaffinity 0); robot
  self-collision and the floor are off, as in the paper; fttestbed.Scene switches them on.

  Joint limits of the real arm are recorded but not enforced (limited="false"), as in the
  paper; load_robot(..., joint_limits=True) enforces them.

  Dynamics: link masses from MHI data; inertias of solid cylinders with each link's
  collision radius and length (Ixx = Iyy = m(3r^2 + L^2)/12, Izz = m r^2/2).
-->
<mujoco model="pa10">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <custom>
    <!-- fttestbed task of the tool site: "pose" (6-D), "position" (3-D) or "xy" (2-D) -->
    <text name="fttestbed.task" data="pose"/>
  </custom>

  <default>
    <default class="pa10">
      <joint type="hinge" limited="false" damping="2.0" armature="0.1"/>
      <motor ctrllimited="true"/>
      <default class="visual">
        <geom type="capsule" contype="0" conaffinity="0" group="2" material="white"/>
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
    <material name="white" rgba="0.92 0.92 0.9 1"/>
    <material name="blue" rgba="0.2 0.35 0.7 1"/>
    <material name="dark" rgba="0.25 0.25 0.28 1"/>
  </asset>

  <worldbody>
    <light name="key" pos="1.5 -1.5 3.0" dir="-0.5 0.5 -1" directional="true"/>
    <light name="fill" pos="-1.5 1.0 2.5" dir="0.5 -0.3 -1" directional="true" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor" contype="0" conaffinity="0"/>
    <body name="base" childclass="pa10">
      <inertial pos="0 0 0.0585" mass="3.04" diaginertia="0.01107 0.01107 0.0152"/>
      <geom class="visual" type="cylinder" size="0.10 0.0585" pos="0 0 0.0585" material="dark"/>
      <geom name="base_col" class="collision" type="cylinder" size="0.10 0.0585" pos="0 0 0.0585"/>
      <body name="link1" pos="0 0 0.117">
        <joint name="joint1" axis="0 0 1" range="-3.0892 3.0892"/>  <!-- +-177 deg -->
        <inertial pos="0 0 0.1" mass="9.78" diaginertia="0.0524 0.0524 0.03961"/>
        <geom class="visual" fromto="0 0 0 0 0 0.198" size="0.09" material="blue"/>
        <geom name="link1_col" class="collision" fromto="0 0 0 0 0 0.198" size="0.09"/>
        <body name="link2" pos="0 0 0.198">
          <joint name="joint2" axis="0 1 0" range="-1.6406 1.6406"/>  <!-- +-94 deg -->
          <inertial pos="0 0 0.1" mass="8.41" diaginertia="0.04149 0.04149 0.02691"/>
          <geom class="visual" fromto="0 0 0 0 0 0.2" size="0.08"/>
          <geom name="link2_col" class="collision" fromto="0 0 0 0 0 0.2" size="0.08"/>
          <body name="link3" pos="0 0 0.2">
            <joint name="joint3" axis="0 0 1" range="-3.0369 3.0369"/>  <!-- +-174 deg -->
            <inertial pos="0 0 0.125" mass="3.52" diaginertia="0.06371 0.06371 0.008624"/>
            <geom class="visual" fromto="0 0 0 0 0 0.25" size="0.07" material="blue"/>
            <geom name="link3_col" class="collision" fromto="0 0 0 0 0 0.25" size="0.07"/>
            <body name="link4" pos="0 0 0.25">
              <joint name="joint4" axis="0 1 0" range="-2.3911 2.3911"/>  <!-- +-137 deg -->
              <inertial pos="0 0 0.1" mass="4.31" diaginertia="0.01892 0.01892 0.009105"/>
              <geom class="visual" fromto="0 0 0 0 0 0.2" size="0.065"/>
              <geom name="link4_col" class="collision" fromto="0 0 0 0 0 0.2" size="0.065"/>
              <body name="link5" pos="0 0 0.2">
                <joint name="joint5" axis="0 0 1" range="-4.4506 4.4506"/>  <!-- +-255 deg -->
                <inertial pos="0 0 0.15" mass="3.45" diaginertia="0.07498 0.07498 0.00621"/>
                <geom class="visual" fromto="0 0 0 0 0 0.3" size="0.06" material="blue"/>
                <geom name="link5_col" class="collision" fromto="0 0 0 0 0 0.3" size="0.06"/>
                <body name="link6" pos="0 0 0.3">
                  <joint name="joint6" axis="0 1 0" range="-2.8798 2.8798"/>  <!-- +-165 deg -->
                  <inertial pos="0 0 0.04" mass="1.46" diaginertia="0.00365 0.00365 0.001825"/>
                  <geom class="visual" fromto="0 0 0 0 0 0.08" size="0.05"/>
                  <geom name="link6_col" class="collision" fromto="0 0 0 0 0 0.08" size="0.05"/>
                  <body name="link7" pos="0 0 0.08">
                    <joint name="joint7" axis="0 0 1" range="-4.4506 4.4506"/>  <!-- +-255 deg -->
                    <inertial pos="0 0 0.03" mass="0.24" diaginertia="0.000224 0.000224 0.000192"/>
                    <geom class="visual" fromto="0 0 0 0 0 0.06" size="0.04" material="dark"/>
                    <geom class="visual" fromto="0 0 0.06 0 0 0.20" size="0.02" material="dark"/>
                    <geom name="link7_col" class="collision" fromto="0 0 0 0 0 0.06" size="0.04"/>
                    <geom name="tool_col" class="collision" fromto="0 0 0.06 0 0 0.20" size="0.02"/>
                    <!-- 0.22 m here + 0.08 m in link6 = 0.30 m from the wrist centre -->
                    <site name="tool" pos="0 0 0.22" size="0.015" rgba="1 0.5 0 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- Pairs that touch at every configuration, ignored when Scene(self_collision=True)
         switches self-contacts on: the base is welded to the world, so MuJoCo's
         parent-child filter does not cover base/link1; link5 and link7 capsules both
         end at the wrist centre (axes 5-7 meet there), 0.08 m apart with radii
         0.06 + 0.04. -->
    <exclude body1="base" body2="link1"/>
    <exclude body1="link5" body2="link7"/>
  </contact>

  <actuator>
    <!-- joint torques [N m]; ranges are the controller's saturation bound, not MHI data -->
    <motor name="joint1" joint="joint1" class="pa10" ctrlrange="-300 300"/>
    <motor name="joint2" joint="joint2" class="pa10" ctrlrange="-300 300"/>
    <motor name="joint3" joint="joint3" class="pa10" ctrlrange="-150 150"/>
    <motor name="joint4" joint="joint4" class="pa10" ctrlrange="-150 150"/>
    <motor name="joint5" joint="joint5" class="pa10" ctrlrange="-60 60"/>
    <motor name="joint6" joint="joint6" class="pa10" ctrlrange="-60 60"/>
    <motor name="joint7" joint="joint7" class="pa10" ctrlrange="-20 20"/>
  </actuator>

  <keyframe>
    <!-- elbow and wrist bent 60 deg: away from the straight-up singularity -->
    <key name="home" qpos="0 0.5236 0 1.0472 0 1.0472 0"/>
  </keyframe>
</mujoco>
