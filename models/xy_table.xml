<!--
  Direct Position Sensing XY table.

  Two stacked leadscrew axes (X below, Y on top of X) carry a camera whose optical
  centre is the tool point.  A fixed LCD above the table shows the desired position.
  Every physical parameter and its origin is listed in models/README.md.

  Each axis is three slide joints, all in metres:
    <axis>_rotor     the motor rotor + screw, in *linear* units s = theta * lead / 2pi.
                     Its armature is the reflected rotor inertia J (2pi/lead)^2, its damping
                     the reflected viscous loss + back-EMF (b + Kt Ke / R)(2pi/lead)^2,
                     its frictionloss the screw/nut Coulomb friction.  The encoder reads it.
                     Linear units keep the screw coupling well scaled (a hinge in rad
                     coupled to a slide in m makes the soft equality violate by ~um).
    <axis>_nut       the nut, coupled to the rotor by the equality <axis>_lead:
                     nut = c0 + c1 s + c2 s^2 + ...  (lead error and thermal growth live in
                     the polynomial; twin/table.py writes it from the scenario).
    <axis>_carriage  the carriage on its guideway (guideway friction), tied to the nut by
                     the tendon <axis>_backlash whose range is +-backlash/2, or, with no
                     backlash, by the equality <axis>_nut_rigid.
  plus <axis>_straightness: a small slide perpendicular to the motion, coupled to the
  carriage by a quadratic polynomial (the guideway's bow).  Squareness tilts the Y guideway
  axis (twin/table.py writes jnt_axis).
-->
<mujoco model="xy_table">
  <compiler angle="radian" autolimits="true"/>
  <!-- 0.5 ms physics step, 4 substeps per 2 ms control cycle: see models/README.md for the
       coupling-violation measurement that chose it. -->
  <option timestep="0.0005" integrator="implicitfast" cone="elliptic" jacobian="dense"
          tolerance="1e-12" iterations="50">
    <flag warmstart="enable"/>
  </option>
  <size memory="4M"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <!-- one sample per pixel: the camera sees a texture (see README, Rendering) -->
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
  </visual>

  <default>
    <default class="drive">
      <!-- rotor + screw in linear units; values derived in models/README.md.  Friction is
           made stiff: MuJoCo's default soft friction lets a screw held below breakaway
           creep at ~0.2 mm/s, a sixth of the dissertation's sine velocity. -->
      <joint type="slide" armature="246.7" damping="12475" frictionloss="0" limited="false"
             solreffriction="0.001 1" solimpfriction="0.9999 0.9999 0.001 0.5 2"/>
    </default>
    <default class="nut">
      <joint type="slide" armature="0" damping="0" frictionloss="0" limited="false"/>
    </default>
    <default class="guideway">
      <!-- the end stops are hard: a stalled 10 V motor pushes 500 N into them -->
      <joint type="slide" damping="2.0" frictionloss="1.0" limited="true" range="-0.06 0.06"
             solreffriction="0.001 1" solimpfriction="0.9999 0.9999 0.001 0.5 2"
             solreflimit="0.001 1" solimplimit="0.99 0.999 0.001 0.5 2"/>
    </default>
    <default class="straightness">
      <joint type="slide" damping="0" frictionloss="0" limited="false"/>
    </default>
    <default class="virtual">
      <!-- bodies that stand for rotating parts: massless in translation, invisible -->
      <geom type="sphere" size="0.001" contype="0" conaffinity="0" group="3" rgba="0 0 0 0" mass="0.001"/>
    </default>
    <default class="structure">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="coupling">
      <equality solref="0.001 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    </default>
    <default class="drive_motor">
      <!-- ctrl is the motor voltage; gear = (Kt / R)(2pi / lead) in N per V -->
      <motor ctrllimited="true" ctrlrange="-10 10" gear="50.27"/>
    </default>
  </default>

  <asset>
    <texture name="lcd_texture" type="2d" builtin="flat" width="512" height="512"
             rgb1="0 0 0" rgb2="0 0 0"/>
    <!-- The LCD glows (emission) and is also lit by the headlight; rgba 0.5 keeps a white
         pixel at ~236 of 255 in the rendered frame, so the response to the texture stays
         linear (a clipped white would bias the anti-aliased edges, hence the centroid). -->
    <material name="lcd_material" texture="lcd_texture" emission="1" specular="0" shininess="0"
              rgba="0.5 0.5 0.5 1"/>
    <material name="base_material" rgba="0.35 0.37 0.4 1"/>
    <material name="x_material" rgba="0.2 0.45 0.75 1"/>
    <material name="y_material" rgba="0.8 0.5 0.2 1"/>
    <material name="frame_material" rgba="0.15 0.15 0.15 1"/>
  </asset>

  <worldbody>
    <light name="room_light" pos="0 0 0.5" dir="0 0 -1" directional="true" diffuse="0.3 0.3 0.3"/>
    <geom name="base" class="structure" type="box" pos="0 0 -0.04" size="0.12 0.12 0.01"
          material="base_material"/>
    <!-- The LCD: 512 x 512 pixels of 0.264 mm (a 135 mm square active area), face down,
         its surface at z = 0.060 m.  The plane's local +z points up, so it is rotated
         180 deg about x to face the camera; twin/display.py owns its texture. -->
    <body name="lcd" pos="0 0 0.060">
      <geom name="lcd_screen" type="plane" size="0.067584 0.067584 0.001" quat="0 1 0 0"
            material="lcd_material" contype="0" conaffinity="0"/>
      <geom name="lcd_bezel" class="structure" type="box" pos="0 0 0.004" size="0.075 0.075 0.003"
            material="frame_material"/>
    </body>

    <!-- X axis -->
    <body name="x_rotor" pos="-0.1 -0.1 -0.02">
      <joint name="x_rotor" class="drive" axis="1 0 0"/>
      <geom name="x_rotor" class="virtual"/>
    </body>
    <body name="x_nut" pos="0 -0.1 -0.02">
      <joint name="x_nut" class="nut" axis="1 0 0"/>
      <geom name="x_nut" class="virtual" mass="0.05"/>
    </body>
    <body name="x_carriage" pos="0 0 -0.025">
      <joint name="x_carriage" class="guideway" axis="1 0 0"/>
      <geom name="x_carriage" class="structure" type="box" size="0.06 0.08 0.005"
            material="x_material" mass="2.0"/>
      <body name="x_straightness">
        <joint name="x_straightness" class="straightness" axis="0 1 0"/>
        <geom name="x_straightness" class="virtual" mass="0.01"/>

        <!-- Y axis, riding on X.  Its guideway axis is (-sin S, cos S, 0) for squareness S. -->
        <body name="y_rotor" pos="-0.1 -0.1 0.01">
          <joint name="y_rotor" class="drive" axis="0 1 0"/>
          <geom name="y_rotor" class="virtual"/>
        </body>
        <body name="y_nut" pos="-0.07 0 0.01">
          <joint name="y_nut" class="nut" axis="0 1 0"/>
          <geom name="y_nut" class="virtual" mass="0.05"/>
        </body>
        <body name="y_carriage" pos="0 0 0.012">
          <joint name="y_carriage" class="guideway" axis="0 1 0"/>
          <geom name="y_carriage" class="structure" type="box" size="0.05 0.05 0.005"
                material="y_material" mass="1.5"/>
          <body name="y_straightness">
            <joint name="y_straightness" class="straightness" axis="1 0 0"/>
            <geom name="y_straightness" class="virtual" mass="0.01"/>
            <!-- camera mount; its optical centre is the tool point -->
            <body name="camera_mount" pos="0 0 0.01">
              <geom name="camera_body" class="structure" type="cylinder" size="0.008 0.01"
                    pos="0 0 0.005" material="frame_material" mass="0.1"/>
              <site name="tool" pos="0 0 0.015" size="0.001"/>
              <!-- looks up (+z world): a MuJoCo camera looks along its -z -->
              <camera name="table_camera" pos="0 0 0.015" quat="0 1 0 0" fovy="15.9"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="x_backlash" limited="true" range="-0.00001 0.00001"
           solreflimit="0.001 1" solimplimit="0.9999 0.9999 0.001 0.5 2">
      <joint joint="x_carriage" coef="1"/>
      <joint joint="x_nut" coef="-1"/>
    </fixed>
    <fixed name="y_backlash" limited="true" range="-0.00001 0.00001"
           solreflimit="0.001 1" solimplimit="0.9999 0.9999 0.001 0.5 2">
      <joint joint="y_carriage" coef="1"/>
      <joint joint="y_nut" coef="-1"/>
    </fixed>
  </tendon>

  <equality>
    <joint name="x_lead" class="coupling" joint1="x_nut" joint2="x_rotor" polycoef="0 1 0 0 0"/>
    <joint name="y_lead" class="coupling" joint1="y_nut" joint2="y_rotor" polycoef="0 1 0 0 0"/>
    <joint name="x_nut_rigid" class="coupling" joint1="x_carriage" joint2="x_nut" polycoef="0 1 0 0 0"/>
    <joint name="y_nut_rigid" class="coupling" joint1="y_carriage" joint2="y_nut" polycoef="0 1 0 0 0"/>
    <joint name="x_bow" class="coupling" joint1="x_straightness" joint2="x_carriage" polycoef="0 0 0 0 0"/>
    <joint name="y_bow" class="coupling" joint1="y_straightness" joint2="y_carriage" polycoef="0 0 0 0 0"/>
  </equality>

  <actuator>
    <motor name="x_motor" class="drive_motor" joint="x_rotor"/>
    <motor name="y_motor" class="drive_motor" joint="y_rotor"/>
  </actuator>

  <sensor>
    <jointpos name="x_screw_position" joint="x_rotor"/>
    <jointpos name="y_screw_position" joint="y_rotor"/>
    <framepos name="tool_position" objtype="site" objname="tool"/>
  </sensor>
</mujoco>
