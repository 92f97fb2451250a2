- steps: 3002368
  steps_per_s: 2172.7
  total_steps: 3002368
  wall_s: 1381.9
