<mujoco model="parallel_gripper scene">
  <include file="gripper.xml"/>
  <statistic center="0 0 0.1" extent="0.4"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>
  <worldbody>
    <light pos="0 0 1" dir="0 0 -1" directional="true"/>
  </worldbody>
</mujoco>
