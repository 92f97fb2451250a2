- steps: 3002368
  steps_per_s: 3950.8
  total_steps: 3002368
  wall_s: 759.9
