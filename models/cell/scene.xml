<mujoco model="cell scene">
  <include file="cell.xml"/>
</mujoco>
