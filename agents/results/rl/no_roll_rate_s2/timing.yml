- steps: 3002368
  steps_per_s: 4270.3
  total_steps: 3002368
  wall_s: 703.1
