<?xml version="1.0"?>
<!-- Differential-drive robot of the cosim project (the paper's WMR, section II: two driving wheels
     and one caster). Written for this project; dimensions are the RobotSpec defaults and are
     rewritten from the scenario by plant/robot.py (robot.radius_m, robot.track_width_m,
     robot.wheel_radius_m, robot.mass_kg). The base frame sits on the axle midpoint, at axle height
     (wheel radius) above the ground; x forward, y left, z up. The wheels collide as spheres of the
     wheel radius: one contact point each, so equal wheel speeds drive straight (a cylinder's line
     contact made the solver pull to one side by about 7 mrad in 3 m). -->
<robot name="cosim_diffbot">
  <link name="base">
    <inertial>
      <origin xyz="-0.03 0 0.045" rpy="0 0 0"/>
      <mass value="4.65"/>
      <inertia ixx="0.05522" ixy="0" ixz="0" iyy="0.05522" iyz="0" izz="0.093"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.2" length="0.15"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.2" length="0.15"/></geometry>
    </collision>
  </link>

  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="0.0001050" ixy="0" ixz="0" iyy="0.0001050" iyz="0" izz="0.0001875"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.15 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="0.0001050" ixy="0" ixz="0" iyy="0.0001050" iyz="0" izz="0.0001875"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.15 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <!-- Passive caster: a sphere on a fixed joint, made frictionless by plant/robot.py. -->
  <link name="caster">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="0.0000125" ixy="0" ixz="0" iyy="0.0000125" iyz="0" izz="0.0000125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </collision>
  </link>
  <joint name="caster_joint" type="fixed">
    <parent link="base"/>
    <child link="caster"/>
    <origin xyz="-0.155 0 -0.025" rpy="0 0 0"/>
  </joint>
</robot>
