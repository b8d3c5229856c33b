<?xml version='1.0' encoding='UTF-8'?>
<nodes>
  <node id="n_start" x="0.00" y="0.00" type="priority"/>
  <node id="n_merge" x="300.00" y="0.00" type="priority"/>
  <node id="n_accel_end" x="450.00" y="0.00" type="priority"/>
  <node id="n_exit" x="750.00" y="0.00" type="priority"/>
  <node id="n_diverge" x="900.00" y="0.00" type="priority"/>
  <node id="n_end" x="1100.00" y="0.00" type="priority"/>
  <node id="n_ramp_start" x="101.65" y="-31.66" type="priority"/>
  <node id="n_offramp_end" x="999.32" y="-17.74" type="priority"/>
</nodes>
