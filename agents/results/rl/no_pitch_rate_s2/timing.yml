- steps: 3002368
  steps_per_s: 3595.2
  total_steps: 3002368
  wall_s: 835.1
