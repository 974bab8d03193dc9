# SMPLX-Lite pipeline configuration. Every key, its default and meaning: config/README.md.
# The default runs the embedded synthetic demo capture with the open body model (no licensed file needed).
captures: config/captures.tsv
frames_per_job: 1
seed: 0
device: auto

synthetic:
  preset: demo
  root: resources/captures/demo
  overrides: {}
  detector:
    pixel_noise: 1.5
    dropout: 0.03
    occluded_detected: 0.1
    swap: 0.02
    outlier: 0.02
  ir_sensor:
    ambient: 0.12
    read_noise: 0.01
    shot_noise: 0.02
    bits: 8
  rgb_noise: 0.01
  ambient: 0.45

capture_check:
  decode: false

body_model:
  name: anny
  anny:
    phenotype_range:
      gender: [0.0, 1.0]
      age: [0.4, 0.9]
      muscle: [0.2, 0.8]
      weight: [0.2, 0.8]
      height: [0.2, 0.8]
      proportions: [0.2, 0.8]
    shape_phenotypes: 200
    residual_shape_components: 10
    regressor_phenotypes: 100
    held_out_phenotypes: 20
    regressor_support: 1200
    regressor_locality: 0.05
    regressor_ridge: 1.0e-9
    max_expressions: 52
    visibility_directions: 256
  smplx:
    path: null
    regions: null
    num_expression: null
    hidden_directions: 128
