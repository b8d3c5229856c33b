<?xml version='1.0' encoding='UTF-8'?>
<routes>
  <vType id="demo_av" color="0,200,0" speedFactor="1.0"/>
  <vType id="demo_env" color="30,90,255"/>
  <route id="av_main" edges="upstream accel main decel offramp"/>
  <flow id="demo_av_main" type="demo_av" route="av_main" begin="0" end="300" vehsPerHour="400" departLane="best" departSpeed="max"/>
  <route id="av_ramp" edges="onramp accel main decel offramp"/>
  <flow id="demo_av_ramp" type="demo_av" route="av_ramp" begin="0" end="300" vehsPerHour="400" departLane="best" departSpeed="max"/>
  <route id="env_main" edges="upstream accel main decel downstream"/>
  <flow id="demo_env_main" type="demo_env" route="env_main" begin="0" end="300" vehsPerHour="400" departLane="best" departSpeed="max"/>
  <route id="env_ramp" edges="onramp accel main decel downstream"/>
  <flow id="demo_env_ramp" type="demo_env" route="env_ramp" begin="0" end="300" vehsPerHour="400" departLane="best" departSpeed="max"/>
</routes>
