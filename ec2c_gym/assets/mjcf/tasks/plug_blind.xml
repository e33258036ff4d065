<!--
  EC2C-PlugBlind: grasp the two-prong plug from its holder and insert it into the socket.
  Plug with an 80 x 64 mm flange at its face: near the faceplate it hides the holes and the hole marker from the wrist camera.

  Plug frame: origin at the centre of the body; the prongs (4 mm square, 16 mm long) point
  along -z from the body's face at z = -0.012 m, centres at x = +-6 mm. Mass 40 g.
-->
<mujoco model="plug_blind">
  <include file="../arx_r5/scene.xml"/>
  <include file="plug_socket.xml"/>

  <default>
    <default class="plug">
      <geom type="box" contype="1" conaffinity="3" condim="4" friction="0.8 0.01 0.001"
            solref="0.003 1" solimp="0.95 0.99 0.0005" density="0" rgba="0.1 0.1 0.1 1"/>
      <default class="prong">
        <geom friction="0.3 0.01 0.001" rgba="0.85 0.7 0.3 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="plug" pos="0.28 0.10 0.042">
      <freejoint name="plug_free"/>
      <inertial pos="0 0 0" mass="0.04" diaginertia="0.000004 0.000004 0.000004"/>
      <geom name="plug_body" class="plug" size="0.012 0.009 0.012"/>
      <geom name="plug_flange" class="plug" size="0.04 0.032 0.0015" pos="0 0 -0.0105" rgba="0.15 0.15 0.15 1"/>
      <geom name="prong_neg_x" class="prong" size="0.002 0.002 0.008" pos="-0.006 0 -0.02"/>
      <geom name="prong_pos_x" class="prong" size="0.002 0.002 0.008" pos="0.006 0 -0.02"/>
      <site name="prong_tip_neg_x" pos="-0.006 0 -0.028" size="0.002" group="4"/>
      <site name="prong_tip_pos_x" pos="0.006 0 -0.028" size="0.002" group="4"/>
    </body>
  </worldbody>

  <sensor>
    <contact name="plug_touch_left" geom1="finger_left_pad" body2="plug" data="found"/>
    <contact name="plug_touch_right" geom1="finger_right_pad" body2="plug" data="found"/>
  </sensor>
</mujoco>
