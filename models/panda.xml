<!--
  Franka Emika Panda (FER), 7-DOF redundant arm, written from its published data.

  Kinematics: Franka's modified (Craig) Denavit-Hartenberg table, "Robot and interface
  specifications", Franka Control Interface documentation (frankaemika.github.io/docs):
      joint  a [m]     d [m]   alpha [deg]
        1    0         0.333     0
        2    0         0         -90
        3    0         0.316     90
        4    0.0825    0         90
        5   -0.0825    0.384    -90
        6    0         0         90
        7    0.088     0         90
      flange 0         0.107     0
  Frame i = frame i-1 * RotX(alpha_i) * TransX(a_i) * RotZ(q_i) * TransZ(d_i). RotZ and TransZ
  commute, so body link<i> is placed at pos = (a_i, -sin(alpha_i) d_i, cos(alpha_i) d_i) with
  quat = RotX(alpha_i) (quat "1 -1 0 0" = -90 deg, "1 1 0 0" = +90 deg about x; MuJoCo
  normalises), and joint<i> is the body's z axis through its origin. The body frames are
  exactly the DH frames, which are also franka_description's link frames. The zero
  configuration is the DH zero (arm straight up); Franka's "ready" pose is the home keyframe.

  Tool site `tool` (and `attachment_site`, the Menagerie name of the same frame): the flange
  frame F, 0.107 m along the joint-7 axis from frame 7, same orientation (DH flange row).

  Joint limits (Franka documentation, same page; limited="true", enforced by default):
      q1, q3, q5, q7  [-2.8973, 2.8973] rad  (+-166 deg)
      q2              [-1.7628, 1.7628] rad  (+-101 deg)
      q4              [-3.0718, -0.0698] rad ([-176, -4] deg)
      q6              [-0.0175, 3.7525] rad  ([-1, 215] deg)
  Torque limits (same page): 87 N m joints 1-4, 12 N m joints 5-7 (motor ctrlrange, gear 1).

  Masses, centres of mass and inertia tensors (about the COM, in the link frame): the identified
  values of C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca, "Dynamic
  Identification of the Franka Emika Panda Robot With Retrieval of Feasible Parameters Using
  Penalty-Based Optimization", IEEE RA-L 4(4), 2019, as shipped in franka_ros
  franka_description/robots/common/inertial.yaml (also used by MuJoCo Menagerie's panda.xml).
  MJCF fullinertia order is Ixx Iyy Izz Ixy Ixz Iyz, the yaml's order xx yy zz xy xz yz.
  Joint damping 1 N m s/rad and armature 0.1 kg m^2: MuJoCo Menagerie panda.xml's values
  (not Franka data; they keep random-torque simulation numerically healthy).

  Collision geometry (class "collision", robot vs obstacles only, as in pa10.xml): capsules
  whose axes follow the collision spheres that NVIDIA cuRobo fitted to franka_description's
  collision meshes (curobo configs/robot/spheres/franka_mesh.yml), each radius the sphere
  radius rounded up to the next 5 mm:
      link0 (base)            r 0.080  base housing, from the joint-1 axis back to the connector block
      link1                   r 0.060  vertical column below joint 2; joint-2 housing along the axis
      link2                   r 0.060  joint-2 housing; upper arm towards joint 3
      link3                   r 0.060  upper arm below the elbow; r 0.055 joint-4 housing
      link4                   r 0.055  joint-4 housing; forearm root
      link5                   r 0.050  forearm end at joint 4 side; r 0.030 slim forearm web;
                              r 0.055  joint-6 housing (wrist)
      link6                   r 0.050  joint-7 housing, 0.088 m off the joint-6 axis
      link7                   r 0.050  flange cylinder up to the flange plane (0.107 m)
  Visual geoms (class "visual") are the same capsules, drawn.
-->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <custom>
    <!-- fttestbed task of the tool site: "pose" (6-D), "position" (3-D) or "xy" (2-D) -->
    <text name="fttestbed.task" data="pose"/>
  </custom>

  <default>
    <default class="panda">
      <!-- solreflimit 0.005 s (2.5 timesteps; MuJoCo's default 0.02 s): with saturating random
           87 N m torques the default lets a limit be overrun by 0.12 rad, this by < 0.03 rad -->
      <joint type="hinge" axis="0 0 1" limited="true" damping="1.0" armature="0.1" solreflimit="0.005 1"/>
      <motor ctrllimited="true" gear="1"/>
      <site group="4" size="0.01"/>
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
    <material name="white" rgba="0.95 0.95 0.95 1"/>
    <material name="dark" rgba="0.25 0.25 0.25 1"/>
  </asset>

  <worldbody>
    <light name="key" pos="1.5 -1.5 3.0" dir="-0.5 0.5 -1" directional="true"/>
    <light name="fill" pos="-1.5 1.0 2.5" dir="0.5 -0.3 -1" directional="true" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor" contype="0" conaffinity="0"/>
    <body name="base" childclass="panda">
      <!-- link0 of franka_description (Gaz et al. 2019) -->
      <inertial pos="-0.041018 -0.00014 0.049974" mass="0.629769"
                fullinertia="0.00315 0.00388 0.004285 8.2904e-07 0.00015 8.2299e-06"/>
      <geom class="visual" fromto="-0.09 0 0.075 0 0 0.075" size="0.08" material="dark"/>
      <geom name="base_col" class="collision" fromto="-0.09 0 0.075 0 0 0.075" size="0.08"/>
      <!-- joint 1: a = 0, d = 0.333, alpha = 0 -->
      <body name="link1" pos="0 0 0.333">
        <joint name="joint1" range="-2.8973 2.8973"/>
        <inertial pos="0.003875 0.002081 -0.04762" mass="4.970684"
                  fullinertia="0.70337 0.70661 0.009117 -0.000139 0.006772 0.019169"/>
        <geom class="visual" fromto="0 0 -0.18 0 0 -0.05" size="0.06"/>
        <geom class="visual" fromto="0 -0.08 0 0 0 0" size="0.06"/>
        <geom name="link1_col" class="collision" fromto="0 0 -0.18 0 0 -0.05" size="0.06"/>
        <geom name="link1_col2" class="collision" fromto="0 -0.08 0 0 0 0" size="0.06"/>
        <!-- joint 2: a = 0, d = 0, alpha = -90 deg -->
        <body name="link2" quat="1 -1 0 0">
          <joint name="joint2" range="-1.7628 1.7628"/>
          <inertial pos="-0.003141 -0.02872 0.003495" mass="0.646926"
                    fullinertia="0.007962 0.02811 0.025995 -0.003925 0.010254 0.000704"/>
          <geom class="visual" fromto="0 0 0 0 0 0.08" size="0.06"/>
          <geom class="visual" fromto="0 -0.05 0 0 -0.19 0" size="0.06"/>
          <geom name="link2_col" class="collision" fromto="0 0 0 0 0 0.08" size="0.06"/>
          <geom name="link2_col2" class="collision" fromto="0 -0.05 0 0 -0.19 0" size="0.06"/>
          <!-- joint 3: a = 0, d = 0.316, alpha = 90 deg -> pos (0, -0.316, 0) -->
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0">
            <joint name="joint3" range="-2.8973 2.8973"/>
            <inertial pos="0.027518 0.039252 -0.066502" mass="3.228604"
                      fullinertia="0.037242 0.036155 0.01083 -0.004761 -0.011396 -0.012805"/>
            <geom class="visual" fromto="0 0 -0.11 0 0 -0.04" size="0.06"/>
            <geom class="visual" fromto="0.0825 0.07 0 0.0825 0 0" size="0.055" material="dark"/>
            <geom name="link3_col" class="collision" fromto="0 0 -0.11 0 0 -0.04" size="0.06"/>
            <geom name="link3_col2" class="collision" fromto="0.0825 0.07 0 0.0825 0 0" size="0.055"/>
            <!-- joint 4: a = 0.0825, d = 0, alpha = 90 deg -->
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0">
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <inertial pos="-0.05317 0.104419 0.027454" mass="3.587895"
                        fullinertia="0.025853 0.019552 0.028323 0.007796 -0.001332 0.008641"/>
              <geom class="visual" fromto="0 0 0 0 0 0.07" size="0.055" material="dark"/>
              <geom class="visual" fromto="-0.0825 0.05 0 -0.0825 0.11 0" size="0.055"/>
              <geom name="link4_col" class="collision" fromto="0 0 0 0 0 0.07" size="0.055"/>
              <geom name="link4_col2" class="collision" fromto="-0.0825 0.05 0 -0.0825 0.11 0" size="0.055"/>
              <!-- joint 5: a = -0.0825, d = 0.384, alpha = -90 deg -> pos (-0.0825, 0.384, 0) -->
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
                <joint name="joint5" range="-2.8973 2.8973"/>
                <inertial pos="-0.011953 0.041065 -0.038437" mass="1.225946"
                          fullinertia="0.035549 0.029474 0.008627 -0.002117 -0.004037 0.000229"/>
                <geom class="visual" fromto="0 0 -0.22 0 0.04 -0.18" size="0.05"/>
                <geom class="visual" fromto="0 0.08 -0.15 0 0.095 -0.05" size="0.03"/>
                <geom class="visual" fromto="0 -0.01 0 0 0.085 0" size="0.055" material="dark"/>
                <geom name="link5_col" class="collision" fromto="0 0 -0.22 0 0.04 -0.18" size="0.05"/>
                <geom name="link5_col2" class="collision" fromto="0 0.08 -0.15 0 0.095 -0.05" size="0.03"/>
                <geom name="link5_col3" class="collision" fromto="0 -0.01 0 0 0.085 0" size="0.055"/>
                <!-- joint 6: a = 0, d = 0, alpha = 90 deg -->
                <body name="link6" quat="1 1 0 0">
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <inertial pos="0.060149 -0.014117 -0.010517" mass="1.666555"
                            fullinertia="0.001964 0.004354 0.005433 0.000109 -0.001158 0.000341"/>
                  <geom class="visual" fromto="0.088 -0.015 0 0.088 0.035 0" size="0.05"/>
                  <geom name="link6_col" class="collision" fromto="0.088 -0.015 0 0.088 0.035 0" size="0.05"/>
                  <!-- joint 7: a = 0.088, d = 0, alpha = 90 deg -->
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0">
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <inertial pos="0.010517 -0.004252 0.061597" mass="0.735522"
                              fullinertia="0.012516 0.010027 0.004815 -0.000428 -0.001196 -0.000741"/>
                    <geom class="visual" fromto="0 0 0.05 0 0 0.057" size="0.05" material="dark"/>
                    <geom name="link7_col" class="collision" fromto="0 0 0.05 0 0 0.057" size="0.05"/>
                    <!-- flange: d = 0.107 along the joint-7 axis, frame F of the DH table -->
                    <site name="tool" pos="0 0 0.107" size="0.015" rgba="1 0.5 0 1" group="0"/>
                    <site name="attachment_site" pos="0 0 0.107"/>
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
         parent-child filter does not cover base/link1; link7's flange capsule sits
         0.088 m off the joint-6 axis, inside link5's wrist housing capsule (radii 0.05 + 0.055),
         as the real joint-7 drive abuts the wrist. -->
    <exclude body1="base" body2="link1"/>
    <exclude body1="link5" body2="link7"/>
  </contact>

  <actuator>
    <!-- joint torques [N m], gear 1; ctrlrange = Franka's published torque limits -->
    <motor name="joint1" joint="joint1" class="panda" ctrlrange="-87 87"/>
    <motor name="joint2" joint="joint2" class="panda" ctrlrange="-87 87"/>
    <motor name="joint3" joint="joint3" class="panda" ctrlrange="-87 87"/>
    <motor name="joint4" joint="joint4" class="panda" ctrlrange="-87 87"/>
    <motor name="joint5" joint="joint5" class="panda" ctrlrange="-12 12"/>
    <motor name="joint6" joint="joint6" class="panda" ctrlrange="-12 12"/>
    <motor name="joint7" joint="joint7" class="panda" ctrlrange="-12 12"/>
  </actuator>

  <keyframe>
    <!-- Franka's "ready" pose (franka_ros / libfranka examples): 0, -45, 0, -135, 0, 90, 45 deg -->
    <key name="home" qpos="0 -0.785398 0 -2.356194 0 1.570796 0.785398"/>
  </keyframe>
</mujoco>
