- steps: 3002368
  steps_per_s: 1998.8
  total_steps: 3002368
  wall_s: 1502.1
