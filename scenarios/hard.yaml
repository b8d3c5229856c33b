# The paper's hard task: 8 AVs, 8 environmental vehicles and a static obstacle in a main lane.
name: hard
description: 8 AVs + 8 environmental vehicles and a stopped vehicle in the right main lane.
autonomous: {main: 5, ramp: 3}
environmental: {main: 6, ramp: 2}
obstacles:
  - {lane: 0, position: 150.0}
time_limit: 80.0
step_length: 0.1
decision_period: 1.0
