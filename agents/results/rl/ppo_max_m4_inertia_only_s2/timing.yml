- steps: 3002368
  steps_per_s: 2540.9
  total_steps: 3002368
  wall_s: 1181.6
