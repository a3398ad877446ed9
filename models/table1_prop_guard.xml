<mujoco model="table1_prop_guard">
  <compiler angle="radian"/>

  <option timestep="2e-06" cone="elliptic"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <default class="tensegrity">
      <geom contype="0" conaffinity="0"/>
      <site size="0.002 0 0" group="4"/>
      <default class="rod">
        <geom size="0.00509454 0 0" type="capsule" group="2" rgba="0.15 0.15 0.17 1"/>
      </default>
      <default class="rod_collision">
        <geom size="0.00509454 0 0" type="capsule" group="3"/>
      </default>
      <default class="node">
        <geom size="0.00509454 0 0" condim="1" group="3" rgba="0.35 0.35 0.4 1"/>
      </default>
      <default class="propeller">
        <site size="0.03175 0.001 0" type="cylinder" group="1" rgba="0.2 0.45 0.85 0.35"/>
        <general ctrlrange="-1.5 2.8" ctrllimited="true"/>
      </default>
      <default class="propeller_reverse_drag">
        <general ctrlrange="-1.5 0" ctrllimited="true"/>
      </default>
      <default class="rod_axial">
        <joint type="slide" group="3"/>
      </default>
      <default class="bending">
        <joint type="ball" group="3"/>
      </default>
      <default class="centre_bending">
        <joint group="3"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="node0" pos="0 0 0.00509454">
      <inertial pos="0 0 0" mass="0.01" diaginertia="1.03818e-07 1.03818e-07 1.03818e-07"/>
      <joint name="node0_free" type="free"/>
      <geom name="node0" class="node"/>
      <site name="node0"/>
      <site name="imu"/>
      <body name="node1" pos="0.0449013 0 0">
        <inertial pos="0 0 0" mass="0.0625" diaginertia="6.4886e-07 6.4886e-07 6.4886e-07"/>
        <joint name="centre_0_1_in_plane" class="centre_bending" stiffness="754.106" damping="1.23303" pos="-0.0449013 0 0"/>
        <joint name="centre_0_1_out_of_plane" class="centre_bending" stiffness="377.053" damping="0.616517" pos="-0.0449013 0 0" axis="0 1 0"/>
        <joint name="arm0_0_1" class="rod_axial" stiffness="5.81101e+07" damping="2902.75" axis="1 0 0"/>
        <geom name="arm0_0_1_visual" class="rod" size="0.00509454 0.0224506" pos="-0.0224506 0 0" quat="0.707107 0 0.707107 0"/>
        <geom name="node1" class="node"/>
        <site name="node1"/>
        <site name="prop0" class="propeller"/>
        <body name="node5" pos="0.03175 0 0">
          <inertial pos="0 0 0" mass="0.01" diaginertia="1.03818e-07 1.03818e-07 1.03818e-07"/>
          <joint name="joint_0_1_5" class="bending" stiffness="220.873" damping="0.115582" pos="-0.03175 0 0"/>
          <joint name="arm0_1_5" class="rod_axial" stiffness="8.21801e+07" damping="3451.97" axis="1 0 0"/>
          <geom name="arm0_1_5_visual" class="rod" size="0.00509454 0.015875" pos="-0.015875 0 0" quat="0.707107 0 0.707107 0"/>
          <geom name="node5" class="node"/>
          <site name="node5"/>
        </body>
      </body>
      <body name="node2" pos="0 0.0449013 0">
        <inertial pos="0 0 0" mass="0.0625" diaginertia="6.4886e-07 6.4886e-07 6.4886e-07"/>
        <joint name="centre_0_2_in_plane" class="centre_bending" stiffness="754.106" damping="1.23303" pos="0 -0.0449013 0"/>
        <joint name="centre_0_2_out_of_plane" class="centre_bending" stiffness="377.053" damping="0.616517" pos="0 -0.0449013 0" axis="-1 0 0"/>
        <joint name="arm1_0_2" class="rod_axial" stiffness="5.81101e+07" damping="2902.75" axis="0 1 0"/>
        <geom name="arm1_0_2_visual" class="rod" size="0.00509454 0.0224506" pos="0 -0.0224506 0" quat="0.707107 -0.707107 0 0"/>
        <geom name="node2" class="node"/>
        <site name="node2"/>
        <site name="prop1" class="propeller"/>
        <body name="node6" pos="0 0.03175 0">
          <inertial pos="0 0 0" mass="0.01" diaginertia="1.03818e-07 1.03818e-07 1.03818e-07"/>
          <joint name="joint_0_2_6" class="bending" stiffness="220.873" damping="0.115582" pos="0 -0.03175 0"/>
          <joint name="arm1_2_6" class="rod_axial" stiffness="8.21801e+07" damping="3451.97" axis="0 1 0"/>
          <geom name="arm1_2_6_visual" class="rod" size="0.00509454 0.015875" pos="0 -0.015875 0" quat="0.707107 -0.707107 0 0"/>
          <geom name="node6" class="node"/>
          <site name="node6"/>
        </body>
      </body>
      <body name="node3" pos="-0.0449013 0 0">
        <inertial pos="0 0 0" mass="0.0625" diaginertia="6.4886e-07 6.4886e-07 6.4886e-07"/>
        <joint name="centre_0_3_in_plane" class="centre_bending" stiffness="754.106" damping="1.23303" pos="0.0449013 0 0"/>
        <joint name="centre_0_3_out_of_plane" class="centre_bending" stiffness="377.053" damping="0.616517" pos="0.0449013 0 0" axis="0 -1 0"/>
        <joint name="arm0_0_3" class="rod_axial" stiffness="5.81101e+07" damping="2902.75" axis="-1 0 0"/>
        <geom name="arm0_0_3_visual" class="rod" size="0.00509454 0.0224506" pos="0.0224506 0 0" quat="0.707107 0 -0.707107 0"/>
        <geom name="node3" class="node"/>
        <site name="node3"/>
        <site name="prop2" class="propeller"/>
        <body name="node7" pos="-0.03175 0 0">
          <inertial pos="0 0 0" mass="0.01" diaginertia="1.03818e-07 1.03818e-07 1.03818e-07"/>
          <joint name="joint_0_3_7" class="bending" stiffness="220.873" damping="0.115582" pos="0.03175 0 0"/>
          <joint name="arm0_3_7" class="rod_axial" stiffness="8.21801e+07" damping="3451.97" axis="-1 0 0"/>
          <geom name="arm0_3_7_visual" class="rod" size="0.00509454 0.015875" pos="0.015875 0 0" quat="0.707107 0 -0.707107 0"/>
          <geom name="node7" class="node"/>
          <site name="node7"/>
        </body>
      </body>
      <body name="node4" pos="0 -0.0449013 0">
        <inertial pos="0 0 0" mass="0.0625" diaginertia="6.4886e-07 6.4886e-07 6.4886e-07"/>
        <joint name="centre_0_4_in_plane" class="centre_bending" stiffness="754.106" damping="1.23303" pos="0 0.0449013 0"/>
        <joint name="centre_0_4_out_of_plane" class="centre_bending" stiffness="377.053" damping="0.616517" pos="0 0.0449013 0" axis="1 0 0"/>
        <joint name="arm1_0_4" class="rod_axial" stiffness="5.81101e+07" damping="2902.75" axis="0 -1 0"/>
        <geom name="arm1_0_4_visual" class="rod" size="0.00509454 0.0224506" pos="0 0.0224506 0" quat="0.707107 0.707107 0 0"/>
        <geom name="node4" class="node"/>
        <site name="node4"/>
        <site name="prop3" class="propeller"/>
        <body name="node8" pos="0 -0.03175 0">
          <inertial pos="0 0 0" mass="0.01" diaginertia="1.03818e-07 1.03818e-07 1.03818e-07"/>
          <joint name="joint_0_4_8" class="bending" stiffness="220.873" damping="0.115582" pos="0 0.03175 0"/>
          <joint name="arm1_4_8" class="rod_axial" stiffness="8.21801e+07" damping="3451.97" axis="0 -1 0"/>
          <geom name="arm1_4_8_visual" class="rod" size="0.00509454 0.015875" pos="0 0.015875 0" quat="0.707107 0.707107 0 0"/>
          <geom name="node8" class="node"/>
          <site name="node8"/>
        </body>
      </body>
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
