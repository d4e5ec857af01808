<mujoco model="rrins scene">
  <include file="rrins.xml"/>

  <statistic center="0 0 0.55" extent="0.9"/>

  <visual>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.25 0.25 0.25" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="135" elevation="-20" offwidth="1280" offheight="960"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0"
      width="512" height="3072"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
      reflectance="0.2"/>
  </asset>

  <worldbody>
    <light name="key_light" pos="1.2 -1.0 2.5" dir="-0.4 0.35 -0.85" directional="false"
      diffuse="0.7 0.7 0.7" castshadow="true"/>
    <light name="fill_light" pos="-1.5 1.5 2.0" dir="0.5 -0.5 -0.7" diffuse="0.35 0.35 0.35"
      castshadow="false"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane"/>
    <camera name="gimbal_view" pos="1.0 -0.85 1.0" xyaxes="0.648 0.762 0 -0.271 0.231 0.934"
      fovy="45"/>
    <camera name="front_view" pos="0 -1.7 0.75" xyaxes="1 0 0 0 0.06 1" fovy="40"/>
  </worldbody>
</mujoco>
