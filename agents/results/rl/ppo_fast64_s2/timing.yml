- steps: 3002368
  steps_per_s: 5058.1
  total_steps: 3002368
  wall_s: 593.6
