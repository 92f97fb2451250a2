- steps: 3002368
  steps_per_s: 2665.5
  total_steps: 3002368
  wall_s: 1126.4
