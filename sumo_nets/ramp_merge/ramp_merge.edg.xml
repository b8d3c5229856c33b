<?xml version='1.0' encoding='UTF-8'?>
<edges>
  <edge id="upstream" to="n_merge" numLanes="2" speed="33.33" from="n_start" width="3.20"/>
  <edge id="onramp" to="n_merge" numLanes="1" speed="25.00" from="n_ramp_start" width="3.20" spreadType="center" shape="101.65,-31.66 270.00,-8.00 300.00,-8.00"/>
  <edge id="accel" to="n_accel_end" numLanes="3" speed="33.33" from="n_merge" width="3.20"/>
  <edge id="main" to="n_exit" numLanes="2" speed="33.33" from="n_accel_end" width="3.20"/>
  <edge id="decel" to="n_diverge" numLanes="3" speed="33.33" from="n_exit" width="3.20"/>
  <edge id="offramp" to="n_offramp_end" numLanes="1" speed="25.00" from="n_diverge" width="3.20" spreadType="center" shape="900.00,-8.00 930.00,-8.00 999.32,-17.74"/>
  <edge id="downstream" to="n_end" numLanes="2" speed="33.33" from="n_diverge" width="3.20"/>
</edges>
