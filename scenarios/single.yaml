# One AV among background traffic: the scenario of the Gymnasium (single-agent) view.
name: single
description: 1 AV starting on the ramp among 6 environmental vehicles.
autonomous: {main: 0, ramp: 1}
environmental: {main: 4, ramp: 2}
time_limit: 80.0
