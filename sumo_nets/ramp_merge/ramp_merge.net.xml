<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-14T16:57:28.401917+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="ramp_merge.nod.xml"/>
        <edge-files value="ramp_merge.edg.xml"/>
        <connection-files value="ramp_merge.con.xml"/>
    </input>

    <output>
        <output-file value="ramp_merge.net.xml"/>
        <output.original-names value="false"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <junctions>
        <no-internal-links value="true"/>
        <no-turnarounds value="true"/>
    </junctions>

    <report>
        <no-warnings value="true"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,-31.66,1100.00,0.00" origBoundary="0.00,-31.66,1100.00,0.00" projParameter="!"/>

    <edge id="accel" from="n_merge" to="n_accel_end" priority="-1">
        <lane id="accel_0" index="0" speed="33.33" length="150.00" width="3.20" acceleration="1" shape="301.50,-8.00 446.00,-8.00"/>
        <lane id="accel_1" index="1" speed="33.33" length="150.00" width="3.20" shape="301.50,-4.80 446.00,-4.80"/>
        <lane id="accel_2" index="2" speed="33.33" length="150.00" width="3.20" shape="301.50,-1.60 446.00,-1.60"/>
    </edge>
    <edge id="decel" from="n_exit" to="n_diverge" priority="-1">
        <lane id="decel_0" index="0" speed="33.33" length="150.00" width="3.20" shape="754.00,-8.00 898.50,-8.00"/>
        <lane id="decel_1" index="1" speed="33.33" length="150.00" width="3.20" shape="754.00,-4.80 898.50,-4.80"/>
        <lane id="decel_2" index="2" speed="33.33" length="150.00" width="3.20" shape="754.00,-1.60 898.50,-1.60"/>
    </edge>
    <edge id="downstream" from="n_diverge" to="n_end" priority="-1">
        <lane id="downstream_0" index="0" speed="33.33" length="200.00" width="3.20" shape="901.50,-4.80 1100.00,-4.80"/>
        <lane id="downstream_1" index="1" speed="33.33" length="200.00" width="3.20" shape="901.50,-1.60 1100.00,-1.60"/>
    </edge>
    <edge id="main" from="n_accel_end" to="n_exit" priority="-1">
        <lane id="main_0" index="0" speed="33.33" length="300.00" width="3.20" shape="454.00,-4.80 746.00,-4.80"/>
        <lane id="main_1" index="1" speed="33.33" length="300.00" width="3.20" shape="454.00,-1.60 746.00,-1.60"/>
    </edge>
    <edge id="offramp" from="n_diverge" to="n_offramp_end" priority="-1" spreadType="center" shape="900.00,-8.00 930.00,-8.00 999.32,-17.74">
        <lane id="offramp_0" index="0" speed="25.00" length="106.64" width="3.20" shape="901.50,-8.00 930.00,-8.00 999.32,-17.74"/>
    </edge>
    <edge id="onramp" from="n_ramp_start" to="n_merge" priority="-1" spreadType="center" shape="101.65,-31.66 270.00,-8.00 300.00,-8.00">
        <lane id="onramp_0" index="0" speed="25.00" length="206.64" width="3.20" shape="101.65,-31.66 270.00,-8.00 298.50,-8.00"/>
    </edge>
    <edge id="upstream" from="n_start" to="n_merge" priority="-1">
        <lane id="upstream_0" index="0" speed="33.33" length="300.00" width="3.20" shape="0.00,-4.80 298.50,-4.80"/>
        <lane id="upstream_1" index="1" speed="33.33" length="300.00" width="3.20" shape="0.00,-1.60 298.50,-1.60"/>
    </edge>

    <junction id="n_accel_end" type="priority" x="450.00" y="0.00" incLanes="accel_0 accel_1 accel_2" intLanes="" shape="454.00,0.00 454.00,-6.40 450.97,-7.23 449.03,-8.77 447.79,-9.36 446.00,-9.60 446.00,0.00">
        <request index="0" response="00" foes="00"/>
        <request index="1" response="00" foes="00"/>
    </junction>
    <junction id="n_diverge" type="priority" x="900.00" y="0.00" incLanes="decel_0 decel_1 decel_2" intLanes="" shape="901.50,0.00 901.50,-9.60 898.50,-9.60 898.50,0.00">
        <request index="0" response="000" foes="000"/>
        <request index="1" response="000" foes="000"/>
        <request index="2" response="000" foes="000"/>
    </junction>
    <junction id="n_end" type="dead_end" x="1100.00" y="0.00" incLanes="downstream_0 downstream_1" intLanes="" shape="1100.00,-6.40 1100.00,0.00"/>
    <junction id="n_exit" type="priority" x="750.00" y="0.00" incLanes="main_0 main_1" intLanes="" shape="754.00,0.00 754.00,-9.60 750.97,-8.77 749.03,-7.23 747.79,-6.64 746.00,-6.40 746.00,0.00">
        <request index="0" response="00" foes="00"/>
        <request index="1" response="00" foes="00"/>
    </junction>
    <junction id="n_merge" type="priority" x="300.00" y="0.00" incLanes="upstream_0 upstream_1 onramp_0" intLanes="" shape="301.50,0.00 301.50,-9.60 298.50,-9.60 298.50,0.00">
        <request index="0" response="000" foes="000"/>
        <request index="1" response="000" foes="000"/>
        <request index="2" response="000" foes="000"/>
    </junction>
    <junction id="n_offramp_end" type="dead_end" x="999.32" y="-17.74" incLanes="offramp_0" intLanes="" shape="999.10,-19.32 999.54,-16.16"/>
    <junction id="n_ramp_start" type="dead_end" x="101.65" y="-31.66" incLanes="" intLanes="" shape="101.43,-30.08 101.87,-33.24"/>
    <junction id="n_start" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.00 0.00,-6.40"/>

    <connection from="accel" to="main" fromLane="1" toLane="0" dir="s" state="M"/>
    <connection from="accel" to="main" fromLane="2" toLane="1" dir="s" state="M"/>
    <connection from="decel" to="offramp" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="decel" to="downstream" fromLane="1" toLane="0" dir="s" state="M"/>
    <connection from="decel" to="downstream" fromLane="2" toLane="1" dir="s" state="M"/>
    <connection from="main" to="decel" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from="main" to="decel" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from="onramp" to="accel" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="upstream" to="accel" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from="upstream" to="accel" fromLane="1" toLane="2" dir="s" state="M"/>

</net>
