- steps: 3002368
  steps_per_s: 2959.9
  total_steps: 3002368
  wall_s: 1014.3
