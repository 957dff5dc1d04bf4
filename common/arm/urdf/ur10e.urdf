<?xml version="1.0"?>
<!-- UR10e for convey, written from the published standard DH parameters:
     d1=0.1807 a2=-0.6127 a3=-0.57155 d4=0.17415 d5=0.11985 d6=0.11655 (m),
     alpha = [pi/2, 0, 0, pi/2, -pi/2, 0]. Every link frame is the DH frame of that link,
     so base_link is the controller's base frame (actual_TCP_pose is expressed in it) and
     tool0 is the flange. A joint's origin holds the previous link's fixed DH part
     Tz(d) Tx(a) Rx(alpha); its axis is that link's z. Joint limits: +-2pi, elbow +-pi;
     speeds 120 deg/s (base, shoulder) and 180 deg/s (elbow, wrists). Visuals are simple
     cylinders along each link, enough to recognise the arm in a viewer. -->
<robot name="ur10e">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.08"/></geometry>
    </visual>
  </link>
  <link name="shoulder_link">
    <visual>
      <origin xyz="0 0 0.09035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.1807"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0825" length="0.165"/></geometry>
    </visual>
  </link>
  <link name="upper_arm_link">
    <visual>
      <origin xyz="-0.30635 0 0" rpy="0 1.57079633 0"/>
      <geometry><cylinder radius="0.075" length="0.6127"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0825" length="0.165"/></geometry>
    </visual>
  </link>
  <link name="forearm_link">
    <visual>
      <origin xyz="-0.285775 0 0" rpy="0 1.57079633 0"/>
      <geometry><cylinder radius="0.06" length="0.57155"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.066" length="0.132"/></geometry>
    </visual>
  </link>
  <link name="wrist_1_link">
    <visual>
      <origin xyz="0 0 0.087075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.17415"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0495" length="0.099"/></geometry>
    </visual>
  </link>
  <link name="wrist_2_link">
    <visual>
      <origin xyz="0 0 0.059925" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.11985"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0495" length="0.099"/></geometry>
    </visual>
  </link>
  <link name="wrist_3_link">
    <visual>
      <origin xyz="0 0 0.058275" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.11655"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0495" length="0.099"/></geometry>
    </visual>
  </link>
  <link name="tool0">
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="330" velocity="2.0943951"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0.1807" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="330" velocity="2.0943951"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.6127 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="150" velocity="3.14159265"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.57155 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="56" velocity="3.14159265"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0 0.17415" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="56" velocity="3.14159265"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.11985" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318531" upper="6.28318531" effort="56" velocity="3.14159265"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0.11655" rpy="0 0 0"/>
  </joint>
</robot>
