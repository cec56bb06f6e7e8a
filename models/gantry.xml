<!-- 2-DOF planar torch robot: a gantry with two slide joints (x, y) carrying a
     torch whose tip moves at a fixed working height above the table. -->
<mujoco model="gantry">
  <compiler angle="radian"/>

  <default>
    <default class="gantry">
      <joint type="slide" damping="0" armature="0.05" limited="true"/>
      <geom contype="0" conaffinity="0" group="1"/>
      <position kp="20000" ctrllimited="true" forcelimited="true" forcerange="-2000 2000"/>
      <default class="rail">
        <geom type="box" rgba="0.25 0.27 0.3 1"/>
      </default>
      <default class="torch">
        <geom type="cylinder" rgba="0.72 0.55 0.2 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="gantry_base" pos="0 0 0" childclass="gantry">
      <body name="bridge" pos="0 0 0.45">
        <inertial pos="0 0 0" mass="20" diaginertia="1 1 1"/>
        <joint name="y" axis="0 1 0" range="-0.5 0.5"/>
        <geom class="rail" size="0.6 0.02 0.02" pos="0 0 0.05"/>
        <body name="carriage" pos="0 0 0">
          <inertial pos="0 0 0" mass="5" diaginertia="0.1 0.1 0.1"/>
          <joint name="x" axis="1 0 0" range="-0.6 0.6"/>
          <geom class="rail" size="0.04 0.04 0.03" pos="0 0 0"/>
          <geom class="torch" size="0.012 0.18" pos="0 0 -0.2"/>
          <geom class="torch" size="0.006 0.02" pos="0 0 -0.4" rgba="0.6 0.45 0.15 1"/>
          <site name="torch_tip" pos="0 0 -0.43" size="0.002" rgba="1 0 0 1"/>
          <camera name="hand_eye" pos="0.06 0 -0.25" xyaxes="0 -1 0 1 0 0" fovy="50"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="x_servo" class="gantry" joint="x" ctrlrange="-0.6 0.6"/>
    <position name="y_servo" class="gantry" joint="y" ctrlrange="-0.5 0.5"/>
  </actuator>
</mujoco>
