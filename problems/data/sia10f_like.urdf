<?xml version="1.0"?>
<robot name="sia10f_like">
  <link name="link_0"></link>
  <link name="link_1"></link>
  <link name="link_2"></link>
  <link name="link_3"></link>
  <link name="link_4"></link>
  <link name="link_5"></link>
  <link name="link_6"></link>
  <link name="link_7"></link>
  <link name="flange"></link>
  <joint name="joint_1" type="revolute">
    <parent link="link_0"/>
    <child link="link_1"/>
    <origin xyz="0.0 0.0 0.2" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="2.2689280275926285" effort="100.0"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.0 0.0 0.15999999999999998" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.9198621771937625" upper="1.9198621771937625" velocity="2.2689280275926285" effort="100.0"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.0 0.0 0.14" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="2.9670597283903604" effort="100.0"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.0 0.0 0.21999999999999997" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-2.2689280275926285" upper="2.2689280275926285" velocity="2.2689280275926285" effort="100.0"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.0 0.0 0.18000000000000005" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 -1.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.490658503988659" effort="100.0"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.0 0.0 0.18000000000000005" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-1.9198621771937625" upper="1.9198621771937625" velocity="3.490658503988659" effort="100.0"/>
  </joint>
  <joint name="joint_7" type="revolute">
    <parent link="link_6"/>
    <child link="link_7"/>
    <origin xyz="0.0 0.0 0.040000000000000036" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 -1.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="6.981317007977318" effort="100.0"/>
  </joint>
  <joint name="joint_flange" type="fixed">
    <parent link="link_7"/>
    <child link="flange"/>
    <origin xyz="0.0 0.0 0.11499999999999999" rpy="0.0 0.0 0.0"/>
  </joint>
</robot>
