<!--
  Single ARX-R5 on the table (table.xml: physics and rendering options, world defaults). The
  table top is the plane z = 0 and the arm's base frame is the world frame, so poses in the
  arm's base frame and in the world coincide.
-->
<mujoco model="arx_r5 scene">
  <include file="arx_r5.xml"/>

  <include file="table.xml"/>

  <statistic center="0.3 0 0.15" extent="0.8"/>

  <worldbody>
    <camera name="side" pos="0.35 -0.75 0.25" xyaxes="1 0 0 0 0.3 0.954" fovy="45"/>
    <camera name="overview" pos="1.0 0.0 0.65" xyaxes="0 1 0 -0.55 0 0.835" fovy="50"/>
  </worldbody>

  <keyframe>
    <!-- home: TCP about 0.25 m forward, 0.15 m above the table, pointing down (identity orientation). -->
    <key name="home" qpos="0 1.4955 1.1175 -1.1928 0 0 0.02 0.02" ctrl="0 1.4955 1.1175 -1.1928 0 0 0.02 0.02"/>
  </keyframe>
</mujoco>
