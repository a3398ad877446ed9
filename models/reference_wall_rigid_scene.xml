<mujoco model="reference_wall_rigid ground scene">
  <include file="reference_wall_rigid.xml" />
  <asset>
    <texture type="skybox" colorspace="auto" name="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072" />
    <texture type="2d" colorspace="auto" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300" />
    <material name="groundplane" texture="groundplane" texrepeat="5 5" texuniform="true" reflectance="0.2" />
    <material name="wall" rgba="0.6 0.6 0.6 0.5" />
    <material name="bark" rgba="0.45 0.3 0.15 1" />
  </asset>
  <worldbody>
    <geom name="ground" size="5 5 0.05" type="plane" priority="1" friction="0.2" solref="0.005" material="groundplane" />
    <light name="sun" pos="0.5 0.5 3" dir="-0.19245 -0.19245 -0.96225" type="directional" />
  </worldbody>
</mujoco>
