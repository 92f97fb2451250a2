- steps: 3002368
  steps_per_s: 2700.9
  total_steps: 3002368
  wall_s: 1111.6
