- steps: 3002368
  steps_per_s: 4214.4
  total_steps: 3002368
  wall_s: 712.4
