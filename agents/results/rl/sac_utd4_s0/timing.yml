- steps: 1000000
  steps_per_s: 383.7
  total_steps: 1000000
  wall_s: 2606.1
