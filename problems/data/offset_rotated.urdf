<?xml version="1.0"?>
<robot name="offset_rotated">
  <link name="world"></link>
  <link name="link_0"></link>
  <link name="link_1"></link>
  <link name="link_2"></link>
  <link name="link_3"></link>
  <link name="link_4"></link>
  <link name="link_5"></link>
  <link name="link_6"></link>
  <link name="link_7"></link>
  <link name="tool0"></link>
  <joint name="mount" type="fixed">
    <parent link="world"/>
    <child link="link_0"/>
    <origin xyz="0.5 -0.2 0.8" rpy="0.3 -0.4 1.1"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="link_0"/>
    <child link="link_1"/>
    <origin xyz="-1.1102230246251565e-16 5.551115123125783e-17 0.124" rpy="1.5443980999167672e-17 6.801639066453594e-17 -5.178371441197825e-18"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-2.8" upper="2.8" velocity="1.7" effort="100.0"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="-5.551115123125783e-17 -1.1102230246251565e-16 0.18600000000000005" rpy="5.287081047965365e-18 4.613241671854937e-17 0.29999999999999993"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-2.8" upper="2.8" velocity="1.8" effort="100.0"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="-0.08177785188481665 -5.551115123125783e-17 0.1934228087406058" rpy="-1.9583715601619878e-17 -0.4000000000000001 -1.2849746706334374e-17"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-2.8" upper="2.8" velocity="1.9" effort="100.0"/>
  </joint>
  <joint name="j4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="3.3306690738754696e-16 -1.1102230246251565e-16 0.20999999999999996" rpy="-6.050111640668763e-17 6.915938147107268e-17 -0.7000000000000001"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-2.8" upper="2.8" velocity="2.0" effort="100.0"/>
  </joint>
  <joint name="j5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.15640689169078215 5.551115123125783e-17 0.0796061193101889" rpy="1.3587707220405344e-16 1.1000000000000003 1.28342511472413e-16"/>
    <axis xyz="0.0 0.0 -1.0"/>
    <limit lower="-2.8" upper="2.8" velocity="2.1" effort="100.0"/>
  </joint>
  <joint name="j6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.023971276930210283 0.04387912809451838 0.2144999999999999" rpy="-6.842445120798126e-17 -1.9739240871495653e-17 -0.5"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-2.8" upper="2.8" velocity="2.2" effort="100.0"/>
  </joint>
  <joint name="j7" type="revolute">
    <parent link="link_6"/>
    <child link="link_7"/>
    <origin xyz="-0.05483288367392347 -0.04999999999999999 0.04351269777894662" rpy="4.381456630019803e-17 -0.9 2.3492778682720624e-18"/>
    <axis xyz="0.0 0.0 -1.0"/>
    <limit lower="-2.8" upper="2.8" velocity="2.3" effort="100.0"/>
  </joint>
  <joint name="jt" type="fixed">
    <parent link="link_7"/>
    <child link="tool0"/>
    <origin xyz="0.008253356149096835 -0.005646424733950384 0.10000000000000009" rpy="0.2000000000000001 -0.09999999999999999 -0.3"/>
  </joint>
</robot>
