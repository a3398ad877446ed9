<mujoco model="table1_prop_guard ground scene">
  <include file="table1_prop_guard.xml" />
  <asset>
    <texture type="skybox" colorspace="auto" name="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072" />
    <texture type="2d" colorspace="auto" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300" />
    <material name="groundplane" texture="groundplane" texrepeat="5 5" texuniform="true" reflectance="0.2" />
    <material name="wall" rgba="0.6 0.6 0.6 0.5" />
    <material name="bark" rgba="0.45 0.3 0.15 1" />
  </asset>
  <worldbody>
    <geom name="ground" size="5 5 0.05" type="plane" contype="0" conaffinity="0" priority="1" friction="0.5" solref="0.005" material="groundplane" />
    <light name="sun" pos="0.5 0.5 3" dir="-0.19245 -0.19245 -0.96225" type="directional" />
  </worldbody>
  <contact>
    <pair geom1="ground" geom2="node0" name="node0_ground" friction="0.5 0.5 0 0 0" solref="-4.33355e+09 0" solimp="0.001 0.001" />
    <pair geom1="ground" geom2="node1" name="node1_ground" friction="0.5 0.5 0 0 0" solref="-7.48699e+08 0" solimp="0.001 0.001" />
    <pair geom1="ground" geom2="node2" name="node2_ground" friction="0.5 0.5 0 0 0" solref="-7.48699e+08 0" solimp="0.001 0.001" />
    <pair geom1="ground" geom2="node3" name="node3_ground" friction="0.5 0.5 0 0 0" solref="-7.48699e+08 0" solimp="0.001 0.001" />
    <pair geom1="ground" geom2="node4" name="node4_ground" friction="0.5 0.5 0 0 0" solref="-7.48699e+08 0" solimp="0.001 0.001" />
    <pair geom1="ground" geom2="node5" name="node5_ground" friction="0.5 0.5 0 0 0" solref="-4.66811e+09 0" solimp="0.001 0.001" />
    <pair geom1="ground" geom2="node6" name="node6_ground" friction="0.5 0.5 0 0 0" solref="-4.66811e+09 0" solimp="0.001 0.001" />
    <pair geom1="ground" geom2="node7" name="node7_ground" friction="0.5 0.5 0 0 0" solref="-4.66811e+09 0" solimp="0.001 0.001" />
    <pair geom1="ground" geom2="node8" name="node8_ground" friction="0.5 0.5 0 0 0" solref="-4.66811e+09 0" solimp="0.001 0.001" />
  </contact>
</mujoco>
