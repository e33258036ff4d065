<!--
  EC2C-Wipe: erase ink marks from the top of an unsecured microwave body with a held wiper.

  Microwave body: a free 0.24 x 0.36 x 0.12 m box (3.5 kg; the env sets the mass from
  ``microwave_mass``) standing on four plastic feet. The feet have priority over the table so
  that the body slides on the table with friction 0.3: about 10 N sideways starts it moving.
  Its top is at z = 0.125 m: with the wiper on it the TCP is at 0.17 m, well inside the arm's
  top-down workspace (above about 0.23 m joint4 reaches its limit). The ink is a 6 x 8 grid of
  15 mm visual-only cells ("ink_cell*", children of the body, so they move with it) on a
  90 x 120 mm patch of the top; the env shows the episode's marks by setting the cells' alpha
  and hides a cell once it is erased.

  Wiper: a free body (100 g, ``wiper_mass``) welded to the arm's TCP site ("wiper_grip"
  constraint, stiff solref): a handle between the fingers and a 40 x 50 mm sponge pad whose
  face is 46 mm below the TCP. Its geoms use contype 4 / conaffinity 1: they collide with the
  world (table, microwave) but not with the robot's own geoms, so the closed fingers never fight
  the weld. The pad's friction (0.6, priority over the microwave's) sets the drag: pressing
  harder than about 35 N drags the body along. "wipe_pad_contact" reports the pad's net
  contact force on the top.
-->
<mujoco model="wipe">
  <include file="../arx_r5/scene.xml"/>

  <default>
    <default class="microwave">
      <geom type="box" contype="1" conaffinity="3" condim="4" friction="0.8 0.02 0.001"
            solref="0.004 1" rgba="0.88 0.88 0.86 1"/>
      <default class="microwave_foot">
        <geom priority="1" friction="0.3 0.01 0.001" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="ink">
        <geom type="box" contype="0" conaffinity="0" group="2" size="0.0075 0.0075 0.0002" rgba="0.1 0.15 0.55 1"/>
      </default>
    </default>
    <default class="wiper">
      <geom type="box" contype="4" conaffinity="1" condim="4" density="0" friction="0.8 0.02 0.001"
            solref="0.004 1" rgba="0.3 0.3 0.35 1"/>
      <default class="wiper_pad">
        <geom priority="1" friction="0.6 0.02 0.001" solref="0.006 1" solimp="0.9 0.95 0.002" rgba="0.95 0.8 0.2 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="microwave_body" pos="0.37 0 0">
      <freejoint name="microwave_free"/>
      <inertial pos="0 0 0.065" mass="3.5" diaginertia="0.042 0.021 0.055"/>
      <geom name="microwave_shell" class="microwave" size="0.12 0.18 0.06" pos="0 0 0.065"/>
      <geom name="microwave_door" class="world_visual" type="box" size="0.001 0.13 0.045" pos="-0.1205 -0.03 0.065" rgba="0.15 0.15 0.18 1"/>
      <geom name="microwave_panel" class="world_visual" type="box" size="0.001 0.03 0.045" pos="-0.1205 0.13 0.065" rgba="0.6 0.6 0.6 1"/>
      <geom name="microwave_foot_1" class="microwave_foot" size="0.01 0.01 0.0025" pos="-0.10 -0.16 0.0025"/>
      <geom name="microwave_foot_2" class="microwave_foot" size="0.01 0.01 0.0025" pos="-0.10 0.16 0.0025"/>
      <geom name="microwave_foot_3" class="microwave_foot" size="0.01 0.01 0.0025" pos="0.10 -0.16 0.0025"/>
      <geom name="microwave_foot_4" class="microwave_foot" size="0.01 0.01 0.0025" pos="0.10 0.16 0.0025"/>
      <site name="microwave_top" pos="0 0 0.125" size="0.005" group="4"/>
      <!-- Ink cells: 6 along x from -0.0675, 8 along y from -0.0525 (15 mm pitch). -->
      <replicate count="6" offset="0.015 0 0">
        <replicate count="8" offset="0 0.015 0">
          <geom name="ink_cell" class="ink" pos="-0.0675 -0.0525 0.1252"/>
        </replicate>
      </replicate>
    </body>

    <body name="wiper" pos="0.25 0 0.15">
      <freejoint name="wiper_free"/>
      <inertial pos="0 0 -0.02" mass="0.1" diaginertia="0.00005 0.00005 0.00005"/>
      <geom name="wiper_handle" class="wiper" size="0.012 0.01 0.02" pos="0 0 -0.006"/>
      <geom name="wiper_back" class="wiper" size="0.02 0.025 0.004" pos="0 0 -0.030"/>
      <geom name="wiper_pad" class="wiper_pad" size="0.02 0.025 0.006" pos="0 0 -0.040"/>
      <site name="wiper_grip" pos="0 0 0" size="0.004" group="4"/>
    </body>
  </worldbody>

  <equality>
    <weld name="wiper_grip" site1="wiper_grip" site2="tcp" solref="0.005 1"/>
  </equality>

  <sensor>
    <contact name="wipe_pad_contact" geom1="wiper_pad" geom2="microwave_shell" reduce="netforce" data="found force"/>
    <!-- The welded wiper's contacts, added to info["tcp_wrench"] (constants.TOOL_CONTACT_SENSOR). -->
    <contact name="tool_contact" subtree1="wiper" reduce="netforce" data="found force torque pos"/>
  </sensor>
</mujoco>
