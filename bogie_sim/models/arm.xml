<!-- 2-DOF planar torch robot: a two-link revolute (SCARA-like) arm whose links
     swing in a horizontal plane 0.3 m above the table and carry a torch whose
     tip is at a fixed working height, 20 mm above the table top (z = 0).

     Placement: the base pedestal stands on the floor 0.1 m off the front
     (-y) edge of the 1.2 m x 0.9 m table, at world (0, -0.55). With links of
     0.45 m and 0.40 m the tip reaches 0.05 m to 0.85 m from the shoulder axis,
     which covers the working area x in [-0.3, 0.3] m, y in [-0.2, 0.2] m
     (nearest point 0.35 m, farthest corner 0.81 m: the elbow is then still
     36 degrees from straight).

     Contract (docs/contracts.md): joints "shoulder" and "elbow" (the links'
     angles; zero = upper arm pointing +y, forearm in line with it, positive
     counter-clockwise seen from above), actuators "shoulder_servo" and
     "elbow_servo", site "torch_tip", camera "hand_eye" beside the torch.

     Drive train, as in gantry.xml: each joint is a geared servo motor (the
     "*_motor" joint, reflected rotor inertia as armature) behind a gearbox
     with play, the fixed tendon "*_backlash" = link - motor limited to the
     dead band; Coulomb friction is the link joint's frictionloss. The XML
     holds no play and no friction; bogie_sim.robot.execute sets both, and the
     servo gains, from RobotConfig.

     Servo gains: kp = 20000 N m/rad (RobotConfig default), kv = 2 zeta
     sqrt(kp I) with zeta = 1 and the inertia the motor moves at the middle of
     the working area (tip at (0, 0), elbow "up" at -99.6 degrees):
       shoulder: links 1.442 + rotor 0.003 + armature 0.3 = 1.745 kg m2 -> kv 374
       elbow:    forearm 0.300 + rotor 0.001 + armature 0.1 = 0.401 kg m2 -> kv 179
     (the shoulder's inertia varies from 1.26 to 2.58 kg m2 over the working
     area; execute() recomputes kv for the path it runs). -->
<mujoco model="arm">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast"/>

  <asset>
    <material name="arm_frame" rgba="0.25 0.27 0.3 1" specular="0.3" shininess="0.3"/>
    <material name="arm_link" rgba="0.85 0.45 0.1 1" specular="0.4" shininess="0.4"/>
    <material name="arm_drive" rgba="0.12 0.12 0.13 1" specular="0.2" shininess="0.2"/>
    <material name="torch_body" rgba="0.72 0.55 0.2 1" specular="0.5" shininess="0.6"/>
    <material name="torch_nozzle" rgba="0.6 0.45 0.15 1" specular="0.5" shininess="0.6"/>
  </asset>

  <default>
    <default class="arm">
      <joint type="hinge" axis="0 0 1"/>
      <geom contype="0" conaffinity="0" group="2" material="arm_link"/>
      <site group="4" size="0.002" rgba="1 0 0 1"/>
      <tendon limited="true" range="-1e-6 1e-6" solreflimit="0.002 1"
        solimplimit="0.99 0.999 0.0001"/>
      <position kp="20000" forcerange="-2000 2000" inheritrange="1"/>
      <default class="guide">
        <!-- Stiff friction regularisation: MuJoCo's default would let a link
             creep under a torque below the friction level. -->
        <joint frictionloss="0" solreffriction="0.002 1" solimpfriction="0.99 0.999 0.0001"/>
      </default>
      <default class="drive">
        <geom type="cylinder" material="arm_drive"/>
        <default class="shoulder_drive">
          <joint armature="0.3" range="-2.8 2.8"/>
        </default>
        <default class="elbow_drive">
          <joint armature="0.1" range="-2.6 2.6"/>
        </default>
      </default>
      <default class="link">
        <geom type="capsule"/>
      </default>
      <default class="torch">
        <geom type="cylinder" material="torch_body"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="arm_base" pos="0 -0.55 0" childclass="arm">
      <geom name="pedestal" type="cylinder" size="0.08 0.55" pos="0 0 -0.3" material="arm_frame"/>
      <geom name="shoulder_housing" class="drive" size="0.07 0.04" pos="0 0 0.21"/>

      <!-- Link frames: x along the link, so zero angle points the arm along +y. -->
      <body name="shoulder_rotor" pos="0 0 0.3" quat="0.70710678 0 0 0.70710678">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.003 0.003 0.003"/>
        <joint name="shoulder_motor" class="shoulder_drive"/>
      </body>
      <body name="upper_arm" pos="0 0 0.3" quat="0.70710678 0 0 0.70710678">
        <inertial pos="0.225 0 0" mass="6" diaginertia="0.005 0.11 0.11"/>
        <joint name="shoulder" class="guide" range="-2.8 2.8"/>
        <geom name="upper_arm_link" class="link" size="0.04" fromto="0 0 0 0.45 0 0"/>

        <body name="elbow_rotor" pos="0.45 0 0">
          <inertial pos="0 0 0" mass="0.3" diaginertia="0.001 0.001 0.001"/>
          <joint name="elbow_motor" class="elbow_drive"/>
          <geom name="elbow_housing" class="drive" size="0.05 0.03" pos="0 0 0.07"/>
        </body>
        <body name="forearm" pos="0.45 0 0">
          <inertial pos="0.24 0 -0.05" mass="4" diaginertia="0.02 0.07 0.07"/>
          <joint name="elbow" class="guide" range="-2.6 2.6"/>
          <geom name="forearm_link" class="link" size="0.03" fromto="0 0 0 0.4 0 0"/>
          <geom name="torch_body" class="torch" size="0.012 0.12" pos="0.4 0 -0.14"/>
          <geom name="torch_nozzle" class="torch" size="0.008 0.02" pos="0.4 0 -0.24"
            material="torch_nozzle"/>
          <site name="torch_tip" pos="0.4 0 -0.28"/>
          <camera name="hand_eye" pos="0.4 -0.06 -0.1" xyaxes="1 0 0 0 1 0" fovy="50"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="shoulder_backlash" class="arm">
      <joint joint="shoulder" coef="1"/>
      <joint joint="shoulder_motor" coef="-1"/>
    </fixed>
    <fixed name="elbow_backlash" class="arm">
      <joint joint="elbow" coef="1"/>
      <joint joint="elbow_motor" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <position name="shoulder_servo" class="arm" joint="shoulder_motor" kv="374"/>
    <position name="elbow_servo" class="arm" joint="elbow_motor" kv="179"/>
  </actuator>

  <!-- The torch tip in the world: what bogie_sim.robot.servo records, read from a rollout
       without re-running the kinematics of every recorded state. -->
  <sensor>
    <framepos name="torch_tip_pos" objtype="site" objname="torch_tip"/>
  </sensor>

  <!-- Folded back beside the pedestal, out of the fixed camera's view: the tip
       at (-0.3, -0.45) m, elbow "up" (bent 136.8 degrees clockwise), the
       upper arm pointing away from the table. qpos order: shoulder_motor,
       shoulder, elbow_motor, elbow. -->
  <keyframe>
    <key name="home" qpos="2.29544 2.29544 -2.3879 -2.3879" ctrl="2.29544 -2.3879"/>
  </keyframe>
</mujoco>
