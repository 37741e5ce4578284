# A graph-level scenario: a plant 20 % heavier than the model, with 4096-count
# encoders and seeded measurement noise. Run it both ways:
#   anat_experiment --params <this file>     anat_offline_sim --params <this file>
# The two agree to the printed digits, and two runs with the same seed are identical.
/**/anat_mock_plant:
  ros__parameters:
    mass_scale: 1.2
    encoder_resolution: [1.0e-05, 0.0015339807878856412, 0.0015339807878856412, 0.0015339807878856412, 0.0015339807878856412]
    position_noise: 2.0e-05
    velocity_noise: 0.001
    seed: 7
