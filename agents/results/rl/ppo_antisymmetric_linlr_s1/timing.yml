- steps: 3002368
  steps_per_s: 3012.7
  total_steps: 3002368
  wall_s: 996.6
