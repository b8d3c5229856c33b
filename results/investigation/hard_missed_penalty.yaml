# The hard task with a missed-exit penalty equal to the collision penalty (investigation of
# TTC + SCS missing the exit more often than TTC alone; see results/investigation/README.md).
name: hard_missed_penalty
description: hard, plus reward.missed = -10 once when an AV passes the exit in a main lane.
autonomous: {main: 5, ramp: 3}
environmental: {main: 6, ramp: 2}
obstacles:
  - {lane: 0, position: 150.0}
time_limit: 80.0
step_length: 0.1
decision_period: 1.0
reward: {missed: -10}
