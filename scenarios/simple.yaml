# The paper's simple task: 4 AVs and 6 environmental vehicles (section 3.1).
name: simple
description: 4 AVs + 6 environmental vehicles merging from the ramp, all AVs bound for the off-ramp.
autonomous: {main: 2, ramp: 2}
environmental: {main: 4, ramp: 2}
time_limit: 80.0
step_length: 0.1
decision_period: 1.0
