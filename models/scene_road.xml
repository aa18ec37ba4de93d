<!--
  Scene: the truck (truck_4x2.xml) over a visual road surface. The road is drawn only:
  the physics never collides with it (contacts are disabled in the truck model; the road
  input is the ctrl of the tyre actuators, see models/README.md). A renderer that wants the
  road to scroll under the wheels moves or re-textures `road_surface` per frame.
-->
<mujoco model="truck_4x2_scene">
  <include file="truck_4x2.xml"/>

  <statistic center="1.8 0 1.2" extent="8"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="-120" elevation="-15" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.6 0.75 0.9" rgb2="1 1 1" width="512" height="512"/>
    <texture name="asphalt" type="2d" builtin="checker" rgb1="0.25 0.25 0.27" rgb2="0.3 0.3 0.32"
             width="256" height="256" mark="edge" markrgb="0.9 0.9 0.9"/>
    <material name="asphalt" texture="asphalt" texrepeat="20 4" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 20" dir="0 0 -1" directional="true"/>
    <!-- Road plane at z = 0 (road height 0), 200 m x 8 m, visual only. -->
    <geom name="road_surface" type="plane" size="100 4 0.1" pos="0 0 0" material="asphalt"
          contype="0" conaffinity="0" group="0"/>
    <camera name="side_view" pos="1.8 -12 2.5" xyaxes="1 0 0 0 0.2 1" mode="fixed"/>
    <camera name="rear_view" pos="-10 -4 3" xyaxes="0.37 -0.93 0 0.2 0.08 1" mode="fixed"/>
  </worldbody>
</mujoco>
