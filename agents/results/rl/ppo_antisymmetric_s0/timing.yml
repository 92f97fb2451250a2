- steps: 3002368
  steps_per_s: 4067.3
  total_steps: 3002368
  wall_s: 738.2
