- steps: 3002368
  steps_per_s: 3197.9
  total_steps: 3002368
  wall_s: 938.9
