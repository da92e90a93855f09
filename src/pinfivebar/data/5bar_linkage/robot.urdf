<robot name="5bar_linkage">
  <link name="base_link"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="5"/><inertia ixx="0.10000000000000001" ixy="0" ixz="0" iyy="0.10000000000000001" iyz="0" izz="0.10000000000000001"/></inertial></link>
  <link name="proximal_1"><inertial><origin xyz="-0.025881904510252088 0.09659258262890684 0" rpy="0 0 0"/><mass value="0.40000000000000002"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial></link>
  <link name="distal_1"><inertial><origin xyz="0.081719890539741311 0.094587840075628607 0" rpy="0 0 0"/><mass value="0.29999999999999999"/><inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.0015" iyz="0" izz="0.0015"/></inertial></link>
  <link name="tip_body_A"><inertial><origin xyz="0.02 0 0" rpy="0 0 0"/><mass value="0.059999999999999998"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial></link>
  <link name="closedloop1_A"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0000000000000001e-09"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="proximal_2"><inertial><origin xyz="0.037622215765823572 0.10336618828644992 0" rpy="0 0 0"/><mass value="0.40000000000000002"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial></link>
  <link name="distal_2"><inertial><origin xyz="-0.081784229736334355 0.087814234418085529 0" rpy="0 0 0"/><mass value="0.29999999999999999"/><inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.0015" iyz="0" izz="0.0015"/></inertial></link>
  <link name="tip_body_B"><inertial><origin xyz="0 -0.014999999999999999 0" rpy="0 0 0"/><mass value="0.040000000000000001"/><inertia ixx="5.0000000000000002e-05" ixy="0" ixz="0" iyy="5.0000000000000002e-05" iyz="0" izz="5.0000000000000002e-05"/></inertial></link>
  <link name="closedloop1_B"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0000000000000001e-09"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="mot1" type="revolute"><origin xyz="-0.10000000000000001 0 0" rpy="0 0 0"/><parent link="base_link"/><child link="proximal_1"/>
    <axis xyz="0 0 1"/><limit lower="-6.28" upper="6.28" effort="20" velocity="30"/>
  </joint>
  <joint name="passive1" type="revolute"><origin xyz="-0.051763809020504176 0.19318516525781368 0" rpy="0 0 0"/><parent link="proximal_1"/><child link="distal_1"/>
    <axis xyz="0 0 1"/><limit lower="-6.28" upper="6.28" effort="20" velocity="30"/>
  </joint>
  <joint name="tip1" type="revolute"><origin xyz="0.16343978107948262 0.18917568015125721 0" rpy="0 0 0"/><parent link="distal_1"/><child link="tip_body_A"/>
    <axis xyz="0 0 1"/><limit lower="-6.28" upper="6.28" effort="20" velocity="30"/>
  </joint>
  <joint name="closedloop1_A_fixed" type="fixed"><origin xyz="0 0 0" rpy="0 0 0"/><parent link="tip_body_A"/><child link="closedloop1_A"/>
  </joint>
  <joint name="mot2" type="revolute"><origin xyz="0.10000000000000001 0 0" rpy="0 0 0"/><parent link="base_link"/><child link="proximal_2"/>
    <axis xyz="0 0 1"/><limit lower="-6.28" upper="6.28" effort="20" velocity="30"/>
  </joint>
  <joint name="passive2" type="revolute"><origin xyz="0.075244431531647143 0.20673237657289983 0" rpy="0 0 0"/><parent link="proximal_2"/><child link="distal_2"/>
    <axis xyz="0 0 1"/><limit lower="-6.28" upper="6.28" effort="20" velocity="30"/>
  </joint>
  <joint name="tip2" type="revolute"><origin xyz="-0.16356845947266871 0.17562846883617106 0" rpy="0 0 0"/><parent link="distal_2"/><child link="tip_body_B"/>
    <axis xyz="0 0 1"/><limit lower="-6.28" upper="6.28" effort="20" velocity="30"/>
  </joint>
  <joint name="closedloop1_B_fixed" type="fixed"><origin xyz="0 0 0" rpy="0 0 0"/><parent link="tip_body_B"/><child link="closedloop1_B"/>
  </joint>
</robot>
