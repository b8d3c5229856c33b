<?xml version='1.0' encoding='UTF-8'?>
<connections>
  <connection from="upstream" to="accel" fromLane="0" toLane="1"/>
  <connection from="upstream" to="accel" fromLane="1" toLane="2"/>
  <connection from="onramp" to="accel" fromLane="0" toLane="0"/>
  <connection from="accel" to="main" fromLane="1" toLane="0"/>
  <connection from="accel" to="main" fromLane="2" toLane="1"/>
  <connection from="main" to="decel" fromLane="0" toLane="1"/>
  <connection from="main" to="decel" fromLane="1" toLane="2"/>
  <connection from="decel" to="offramp" fromLane="0" toLane="0"/>
  <connection from="decel" to="downstream" fromLane="1" toLane="0"/>
  <connection from="decel" to="downstream" fromLane="2" toLane="1"/>
</connections>
