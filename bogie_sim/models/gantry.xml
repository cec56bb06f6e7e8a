<!-- 2-DOF planar torch robot: a gantry with two slide axes (x, y) carrying a
     torch whose tip moves at a fixed working height, 20 mm above the table
     top (z = 0), i.e. 10 mm above a 10 mm plate.

     Contract (docs/contracts.md): joints "x" and "y" are the carriage's and
     the bridge's positions, so the torch tip is at world (qx, qy); actuators
     "x_servo" and "y_servo"; site "torch_tip"; camera "hand_eye" on the
     carriage.

     Drive train. Each axis is a servo motor (rack and pinion) behind a
     transmission with play:
       - the "*_motor" joint is the motor side (pinion and reflected rotor
         inertia as armature); the position servo and its encoder act on it;
       - the load joint ("x", "y") is the carriage / bridge on its guide rails;
         Coulomb friction of the guides is the load joint's frictionloss;
       - the fixed tendon "*_backlash" = load - motor is limited to the dead
         band [-b/2, b/2]: inside it no force passes, at its ends the limit
         constraint pushes the load. solreflimit/solimplimit make that contact
         a stiff drive train (about 80 Hz), not a soft spring.
     The XML holds a play of +-1 um (no backlash) and zero friction;
     bogie_sim.robot.execute sets both, and the servo gains, from RobotConfig.

     Servo gains: kp = 20000 N/m (RobotConfig default), kv = 2 zeta sqrt(kp m)
     with zeta = 1 and the mass the motor moves when the play is taken up:
       x: carriage 5 + pinion 0.5 + armature 0.25             =  5.75 kg -> kv  678
       y: bridge 20 + x pinion 0.5 + carriage 5 + y pinion 0.5
          + armature 0.25                                     = 26.25 kg -> kv 1449 -->
<mujoco model="gantry">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast"/>

  <asset>
    <material name="gantry_frame" rgba="0.25 0.27 0.3 1" specular="0.3" shininess="0.3"/>
    <material name="gantry_drive" rgba="0.12 0.12 0.13 1" specular="0.2" shininess="0.2"/>
    <material name="torch_body" rgba="0.72 0.55 0.2 1" specular="0.5" shininess="0.6"/>
    <material name="torch_nozzle" rgba="0.6 0.45 0.15 1" specular="0.5" shininess="0.6"/>
  </asset>

  <default>
    <default class="gantry">
      <joint type="slide"/>
      <geom type="box" contype="0" conaffinity="0" group="2" material="gantry_frame"/>
      <site group="4" size="0.002" rgba="1 0 0 1"/>
      <tendon limited="true" range="-1e-6 1e-6" solreflimit="0.002 1"
        solimplimit="0.99 0.999 0.0001"/>
      <position kp="20000" forcerange="-1000 1000" inheritrange="1"/>
      <default class="guide">
        <!-- Stiff friction regularisation: with MuJoCo's default the load would
             creep at ~1 mm/s under a force below the friction level. -->
        <joint frictionloss="0" solreffriction="0.002 1" solimpfriction="0.99 0.999 0.0001"/>
      </default>
      <default class="drive">
        <joint armature="0.25"/>
        <geom material="gantry_drive"/>
      </default>
      <default class="torch">
        <geom type="cylinder" material="torch_body"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="gantry_base" childclass="gantry">
      <!-- Fixed frame: two side rails along y outside the 1.2 m x 0.9 m table,
           on posts standing on the workshop floor (z = -0.85). -->
      <geom name="rail_px" size="0.03 0.56 0.03" pos="0.7 0 0.47"/>
      <geom name="rail_nx" size="0.03 0.56 0.03" pos="-0.7 0 0.47"/>
      <geom name="post_px_py" size="0.03 0.03 0.645" pos="0.7 0.53 -0.235"/>
      <geom name="post_px_ny" size="0.03 0.03 0.645" pos="0.7 -0.53 -0.235"/>
      <geom name="post_nx_py" size="0.03 0.03 0.645" pos="-0.7 0.53 -0.235"/>
      <geom name="post_nx_ny" size="0.03 0.03 0.645" pos="-0.7 -0.53 -0.235"/>

      <body name="y_pinion" pos="0 0 0.45">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
        <joint name="y_motor" class="drive" axis="0 1 0" range="-0.5 0.5"/>
        <geom name="y_motor_housing" class="drive" size="0.04 0.04 0.04" pos="0.7 0 0.09"/>
      </body>
      <body name="bridge" pos="0 0 0.45">
        <inertial pos="0 0 0.05" mass="20" diaginertia="0.05 3.6 3.6"/>
        <joint name="y" class="guide" axis="0 1 0" range="-0.5 0.5"/>
        <geom name="bridge_beam" size="0.74 0.025 0.025" pos="0 0 0.05"/>
        <geom name="bridge_shoe_px" size="0.05 0.06 0.02" pos="0.7 0 0.045"/>
        <geom name="bridge_shoe_nx" size="0.05 0.06 0.02" pos="-0.7 0 0.045"/>

        <body name="x_pinion">
          <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
          <joint name="x_motor" class="drive" axis="1 0 0" range="-0.6 0.6"/>
        </body>
        <body name="carriage">
          <inertial pos="0 0 -0.1" mass="5" diaginertia="0.1 0.1 0.02"/>
          <joint name="x" class="guide" axis="1 0 0" range="-0.6 0.6"/>
          <geom name="carriage_block" size="0.05 0.045 0.035" pos="0 -0.06 0.05"/>
          <geom name="x_motor_housing" class="drive" size="0.03 0.03 0.03" pos="0 -0.06 0.115"/>
          <geom name="torch_arm" size="0.015 0.03 0.015" pos="0 -0.03 0.02"/>
          <geom name="torch_body" class="torch" size="0.012 0.18" pos="0 0 -0.2"/>
          <geom name="torch_nozzle" class="torch" size="0.008 0.02" pos="0 0 -0.4"
            material="torch_nozzle"/>
          <site name="torch_tip" pos="0 0 -0.43"/>
          <camera name="hand_eye" pos="0.06 0 -0.25" xyaxes="0 -1 0 1 0 0" fovy="50"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="y_backlash" class="gantry">
      <joint joint="y" coef="1"/>
      <joint joint="y_motor" coef="-1"/>
    </fixed>
    <fixed name="x_backlash" class="gantry">
      <joint joint="x" coef="1"/>
      <joint joint="x_motor" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <position name="x_servo" class="gantry" joint="x_motor" kv="678.2"/>
    <position name="y_servo" class="gantry" joint="y_motor" kv="1449.1"/>
  </actuator>

  <!-- The torch tip in the world: what bogie_sim.robot.servo records, read from a rollout
       without re-running the kinematics of every recorded state. -->
  <sensor>
    <framepos name="torch_tip_pos" objtype="site" objname="torch_tip"/>
  </sensor>

  <!-- Parked out of the fixed camera's view: the bridge at y = -0.4 m and the
       torch at the -x end, where the planner starts the weld. -->
  <keyframe>
    <key name="home" qpos="-0.4 -0.4 -0.45 -0.45" ctrl="-0.45 -0.4"/>
  </keyframe>
</mujoco>
