<mujoco model="reference_wall_rigid">
  <compiler angle="radian"/>

  <option timestep="0.001" integrator="implicitfast" cone="elliptic"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <default class="tensegrity">
      <geom contype="0" conaffinity="0"/>
      <site size="0.002 0 0" group="4"/>
      <default class="rod">
        <geom size="0.004 0 0" type="capsule" group="2" rgba="0.15 0.15 0.17 1"/>
      </default>
      <default class="rod_collision">
        <geom size="0.004 0 0" type="capsule" contype="1" conaffinity="1" group="3"/>
      </default>
      <default class="node">
        <geom size="0.004 0 0" condim="1" group="3" rgba="0.35 0.35 0.4 1"/>
      </default>
      <default class="propeller">
        <site size="0.03175 0.001 0" type="cylinder" group="1" rgba="0.2 0.45 0.85 0.35"/>
        <general ctrlrange="-1.5 2.8" ctrllimited="true"/>
      </default>
      <default class="propeller_reverse_drag">
        <general ctrlrange="-1.5 0" ctrllimited="true"/>
      </default>
      <default class="string_visual">
        <geom size="0.0005 0 0" type="capsule" group="2" rgba="0.95 0.75 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="vehicle" pos="0 0 0.114">
      <inertial pos="0 0 0" quat="0 0.707107 0 0.707107" mass="0.3" diaginertia="0.00151243 0.00126042 0.000756182"/>
      <joint name="vehicle_free" type="free"/>
      <geom name="rod0_0_1" class="rod_collision" size="0.004 0.11" pos="0 0 -0.055" quat="0.707107 0 -0.707107 0"/>
      <geom name="rod0_0_1_visual" class="rod" size="0.004 0.11" pos="0 0 -0.055" quat="0.707107 0 -0.707107 0"/>
      <geom name="rod1_2_3" class="rod_collision" size="0.004 0.11" pos="0 0 0.055" quat="0.707107 0 -0.707107 0"/>
      <geom name="rod1_2_3_visual" class="rod" size="0.004 0.11" pos="0 0 0.055" quat="0.707107 0 -0.707107 0"/>
      <geom name="rod2_4_12" class="rod_collision" size="0.004 0.039125" pos="-0.055 -0.070875 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod2_4_12_visual" class="rod" size="0.004 0.039125" pos="-0.055 -0.070875 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod2_12_13" class="rod_collision" size="0.004 0.03175" pos="-0.055 0 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod2_12_13_visual" class="rod" size="0.004 0.03175" pos="-0.055 0 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod2_13_5" class="rod_collision" size="0.004 0.039125" pos="-0.055 0.070875 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod2_13_5_visual" class="rod" size="0.004 0.039125" pos="-0.055 0.070875 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod3_6_14" class="rod_collision" size="0.004 0.039125" pos="0.055 -0.070875 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod3_6_14_visual" class="rod" size="0.004 0.039125" pos="0.055 -0.070875 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod3_14_15" class="rod_collision" size="0.004 0.03175" pos="0.055 0 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod3_14_15_visual" class="rod" size="0.004 0.03175" pos="0.055 0 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod3_15_7" class="rod_collision" size="0.004 0.039125" pos="0.055 0.070875 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod3_15_7_visual" class="rod" size="0.004 0.039125" pos="0.055 0.070875 0" quat="0.707107 0.707107 0 0"/>
      <geom name="rod4_8_9" class="rod_collision" size="0.004 0.11" pos="0 -0.055 0" quat="0 1 0 0"/>
      <geom name="rod4_8_9_visual" class="rod" size="0.004 0.11" pos="0 -0.055 0" quat="0 1 0 0"/>
      <geom name="rod5_10_11" class="rod_collision" size="0.004 0.11" pos="0 0.055 0" quat="0 1 0 0"/>
      <geom name="rod5_10_11_visual" class="rod" size="0.004 0.11" pos="0 0.055 0" quat="0 1 0 0"/>
      <geom name="string_0_4_visual" class="string_visual" size="0.0005 0.067361" pos="-0.0825 -0.055 -0.0275" quat="0.543945 -0.750533 -0.375266 0"/>
      <geom name="string_0_5_visual" class="string_visual" size="0.0005 0.067361" pos="-0.0825 0.055 -0.0275" quat="0.543945 0.750533 -0.375266 0"/>
      <geom name="string_0_8_visual" class="string_visual" size="0.0005 0.067361" pos="-0.055 -0.0275 -0.0825" quat="0.839121 -0.243259 -0.486519 0"/>
      <geom name="string_0_10_visual" class="string_visual" size="0.0005 0.067361" pos="-0.055 0.0275 -0.0825" quat="0.839121 0.243259 -0.486519 0"/>
      <geom name="string_1_6_visual" class="string_visual" size="0.0005 0.067361" pos="0.0825 -0.055 -0.0275" quat="0.543945 -0.750533 0.375266 0"/>
      <geom name="string_1_7_visual" class="string_visual" size="0.0005 0.067361" pos="0.0825 0.055 -0.0275" quat="0.543945 0.750533 0.375266 0"/>
      <geom name="string_1_8_visual" class="string_visual" size="0.0005 0.067361" pos="0.055 -0.0275 -0.0825" quat="0.839121 -0.243259 0.486519 0"/>
      <geom name="string_1_10_visual" class="string_visual" size="0.0005 0.067361" pos="0.055 0.0275 -0.0825" quat="0.839121 0.243259 0.486519 0"/>
      <geom name="string_2_4_visual" class="string_visual" size="0.0005 0.067361" pos="-0.0825 -0.055 0.0275" quat="0.839121 -0.486519 -0.243259 0"/>
      <geom name="string_2_5_visual" class="string_visual" size="0.0005 0.067361" pos="-0.0825 0.055 0.0275" quat="0.839121 0.486519 -0.243259 0"/>
      <geom name="string_2_9_visual" class="string_visual" size="0.0005 0.067361" pos="-0.055 -0.0275 0.0825" quat="0.543945 -0.375266 -0.750533 0"/>
      <geom name="string_2_11_visual" class="string_visual" size="0.0005 0.067361" pos="-0.055 0.0275 0.0825" quat="0.543945 0.375266 -0.750533 0"/>
      <geom name="string_3_6_visual" class="string_visual" size="0.0005 0.067361" pos="0.0825 -0.055 0.0275" quat="0.839121 -0.486519 0.243259 0"/>
      <geom name="string_3_7_visual" class="string_visual" size="0.0005 0.067361" pos="0.0825 0.055 0.0275" quat="0.839121 0.486519 0.243259 0"/>
      <geom name="string_3_9_visual" class="string_visual" size="0.0005 0.067361" pos="0.055 -0.0275 0.0825" quat="0.543945 -0.375266 0.750533 0"/>
      <geom name="string_3_11_visual" class="string_visual" size="0.0005 0.067361" pos="0.055 0.0275 0.0825" quat="0.543945 0.375266 0.750533 0"/>
      <geom name="string_4_8_visual" class="string_visual" size="0.0005 0.067361" pos="-0.0275 -0.0825 -0.055" quat="0.953021 0.214186 -0.214186 0"/>
      <geom name="string_4_9_visual" class="string_visual" size="0.0005 0.067361" pos="-0.0275 -0.0825 0.055" quat="0.302905 0.673887 -0.673887 0"/>
      <geom name="string_5_10_visual" class="string_visual" size="0.0005 0.067361" pos="-0.0275 0.0825 -0.055" quat="0.953021 -0.214186 -0.214186 0"/>
      <geom name="string_5_11_visual" class="string_visual" size="0.0005 0.067361" pos="-0.0275 0.0825 0.055" quat="0.302905 -0.673887 -0.673887 0"/>
      <geom name="string_6_8_visual" class="string_visual" size="0.0005 0.067361" pos="0.0275 -0.0825 -0.055" quat="0.953021 0.214186 0.214186 0"/>
      <geom name="string_6_9_visual" class="string_visual" size="0.0005 0.067361" pos="0.0275 -0.0825 0.055" quat="0.302905 0.673887 0.673887 0"/>
      <geom name="string_7_10_visual" class="string_visual" size="0.0005 0.067361" pos="0.0275 0.0825 -0.055" quat="0.953021 -0.214186 0.214186 0"/>
      <geom name="string_7_11_visual" class="string_visual" size="0.0005 0.067361" pos="0.0275 0.0825 0.055" quat="0.302905 -0.673887 0.673887 0"/>
      <site name="node0" pos="-0.11 0 -0.055"/>
      <site name="node1" pos="0.11 0 -0.055"/>
      <site name="node2" pos="-0.11 0 0.055"/>
      <site name="node3" pos="0.11 0 0.055"/>
      <site name="node4" pos="-0.055 -0.11 0"/>
      <site name="node5" pos="-0.055 0.11 0"/>
      <site name="node6" pos="0.055 -0.11 0"/>
      <site name="node7" pos="0.055 0.11 0"/>
      <site name="node8" pos="0 -0.055 -0.11"/>
      <site name="node9" pos="0 -0.055 0.11"/>
      <site name="node10" pos="0 0.055 -0.11"/>
      <site name="node11" pos="0 0.055 0.11"/>
      <site name="node12" pos="-0.055 -0.03175 0"/>
      <site name="node13" pos="-0.055 0.03175 0"/>
      <site name="node14" pos="0.055 -0.03175 0"/>
      <site name="node15" pos="0.055 0.03175 0"/>
      <site name="prop0" class="propeller" pos="-0.055 -0.03175 0"/>
      <site name="prop1" class="propeller" pos="-0.055 0.03175 0"/>
      <site name="prop2" class="propeller" pos="0.055 -0.03175 0"/>
      <site name="prop3" class="propeller" pos="0.055 0.03175 0"/>
      <site name="imu"/>
    </body>
  </worldbody>

  <actuator>
    <general name="prop0" class="propeller" site="prop0" gear="0 0 1 0 0 0.009975"/>
    <general name="prop0_reverse_drag" class="propeller_reverse_drag" site="prop0" gear="0 0 0 0 0 0.006325"/>
    <general name="prop1" class="propeller" site="prop1" gear="0 0 1 0 0 -0.009975"/>
    <general name="prop1_reverse_drag" class="propeller_reverse_drag" site="prop1" gear="0 0 0 0 0 -0.006325"/>
    <general name="prop2" class="propeller" site="prop2" gear="0 0 1 0 0 -0.009975"/>
    <general name="prop2_reverse_drag" class="propeller_reverse_drag" site="prop2" gear="0 0 0 0 0 -0.006325"/>
    <general name="prop3" class="propeller" site="prop3" gear="0 0 1 0 0 0.009975"/>
    <general name="prop3_reverse_drag" class="propeller_reverse_drag" site="prop3" gear="0 0 0 0 0 0.006325"/>
  </actuator>

  <sensor>
    <gyro site="imu" name="imu_gyro"/>
    <accelerometer site="imu" name="imu_accelerometer"/>
    <framequat objtype="site" objname="imu" name="imu_quat"/>
    <framepos objtype="site" objname="imu" name="imu_pos"/>
    <framelinvel objtype="site" objname="imu" name="imu_linvel"/>
  </sensor>
</mujoco>
