- steps: 3002368
  steps_per_s: 4146.4
  total_steps: 3002368
  wall_s: 724.1
