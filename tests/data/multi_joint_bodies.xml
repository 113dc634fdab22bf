<mujoco model="multi_joint_bodies">
  <!-- Bodies with several hinge joints whose anchors are off the body origin (issue: the chain
       bound must let each earlier joint see the later joints' frame shifts). -->
  <compiler angle="radian"/>
  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.05" contype="0" conaffinity="0"/>
    <body name="b1" pos="0 0 0.3" quat="0.9 0.1 0.3 0.2">
      <joint name="j1" axis="0 0 1" pos="0.2 0.1 0" limited="false"/>
      <joint name="j2" axis="1 0 0" pos="0 0.3 0.1" limited="false"/>
      <geom name="c1" type="capsule" fromto="0 0 0 0.4 0.1 0.2" size="0.05" contype="1"/>
      <body name="b2" pos="0.4 0.1 0.2" quat="0.7 0.7 0 0">
        <joint name="j3" axis="0 1 0" pos="0.1 0 0.2" limited="false"/>
        <joint name="j4" axis="0.3 0.5 0.8" pos="-0.2 0.1 0" limited="false"/>
        <joint name="j5" axis="0 0 1" pos="0 0.25 0" limited="false"/>
        <geom name="c2" type="capsule" fromto="0.1 0.1 0 0.5 -0.1 0.1" size="0.04" contype="1"/>
        <geom name="s2" type="sphere" pos="0.3 0.2 0.1" size="0.06" contype="1"/>
        <site name="tool" pos="0.5 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
