<!--
  The workbench shared by every scene: a table whose top is the plane z = 0, a light, the world
  geom defaults (class "world": collides with the robots and with each other), and the physics
  and rendering options.

  Physics: 480 Hz (8 substeps per 60 Hz control tick), implicitfast, elliptic friction cones.
  Rendering defaults are set for CPU (Mesa llvmpipe) rendering: no shadows, no multisampling.
-->
<mujoco model="table">
  <option timestep="0.00208333333333333" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-25" offwidth="640" offheight="480"/>
    <quality shadowsize="0" offsamples="0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.55 0.5 0.45" rgb2="0.5 0.45 0.4" width="256" height="256"/>
    <material name="table" texture="grid" texrepeat="8 8" reflectance="0"/>
  </asset>

  <default>
    <default class="world">
      <geom contype="1" conaffinity="3" condim="4" friction="0.8 0.02 0.001" solref="0.004 1"/>
      <default class="world_visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0.3 -0.5 1.2" dir="0 0.4 -1" castshadow="false" diffuse="0.5 0.5 0.5"/>
    <!-- The third size is the render grid (MuJoCo lights planes per vertex): 5 cm, as
         Menagerie's floors. A 1 cm grid made the table 40,000 quads, 1.5 of the 3 ms that a
         96 x 96 frame took on a software renderer. -->
    <geom name="table" class="world" type="plane" size="1.0 1.0 0.05" material="table"/>
  </worldbody>
</mujoco>
