- steps: 3002368
  steps_per_s: 3128.9
  total_steps: 3002368
  wall_s: 959.6
