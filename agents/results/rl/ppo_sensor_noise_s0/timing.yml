- steps: 3002368
  steps_per_s: 2966.1
  total_steps: 3002368
  wall_s: 1012.2
