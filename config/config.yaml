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

calibration:
  method: charuco
  distortion: k1k2
  min_corners: 24
  min_views: 2
  min_view_corners: 6
  max_rms: 1.0
  anchor: camera
  reference_camera: null
  board_view: 0
  robust_scale: 1.0
  max_iterations: 100

segmentation:
  rgb_threshold: 0.06
  shadow_ratio: [0.4, 0.97]
  shadow_chroma: 0.025
  ir_threshold: 0.03
  ir_brightening: 0.01
  ir_window: 5
  blur: 0.0
  opening: 3
  closing: 5
  min_component: 0.05
  max_hole: 0.01
  model: null

stereo:
  depth_range: [1.0, 5.0]
  num_disparities: null
  block_size: 5
  pre_filter_cap: 63
  uniqueness: 10
  speckle_window: 50
  speckle_range: 2
  filter: lr
  wls_lambda: 4000.0
  wls_sigma: 1.2
  min_confidence: 0.3
  max_lr_difference: 1.0
  model: null

scan:
  voxel: 0.004
  outlier_neighbours: 20
  outlier_std: 2.0
  normal_neighbours: 30
  method: open3d
  depth: 8
  density_quantile: 0.03
  trim_distance: 0.015
  max_hole: 0.05
  target_faces: 60000
  min_points: 2000

keypoints:
  backend: annots
  annots:
    source: auto
    person: null
  openpose:
    body_model: null
    body_weights: null
    hand_model: null
    hand_weights: null
    face_model: null
    face_weights: null
    body_input_size: [656, 368]
    hand_input_size: [368, 368]
    face_input_size: [368, 368]
    channels: bgr
    input_mean: 0.5
    input_std: 1.0
    body_threshold: 0.05
    hand_threshold: 0.2
    face_threshold: 0.4
    box_threshold: 0.25
    hand_box_offset: 0.33
    hand_box_scale: 1.5
    face_box_scale: 1.0
    mirror_left_hand: true
  onnx:
    model: null
    input_size: null
    simcc_split_ratio: 2.0
    mean: [0.485, 0.456, 0.406]
    std: [0.229, 0.224, 0.225]
    channels: rgb
    threshold: 0.3
    box: null
    box_padding: 1.25

triangulation:
  threshold: 6.0
  confidence: 0.999
  sample_views: 2
  max_iterations: 200
  batch: 4
  min_inliers: 3
  min_confidence: 0.05
  selection: inliers
  refine_iterations: 1

fit:
  sigma_3d: 0.03
  sigma_3d_initial: 0.5
  sigma_2d: 8.0
  min_confidence: 0.05
  weight_3d: 1.0
  weight_2d: 0.1
  weight_limbs: 1.0
  weight_shape: 1.0e-3
  weight_expression: 1.0e-3
  weight_pose_body: 1.0e-3
  weight_pose_hands: 1.0e-3
  weight_pose_face: 1.0e-2
  weight_limits: 1.0
  weight_smooth: 1.0
  sigma_smooth: 0.02
  pose_limit_body: 2.5
  pose_limit_hands: 1.8
  pose_limit_face: 0.5
  iterations: [50, 30, 80, 60, 60]
  free_shape_in_refine: true

lite:
  regions: [eyeballs, mouth_cavity, tongue, teeth, nostrils, inner_ears, toe_seams, inner_lips, eye_sockets, hidden]
  hidden_directions: 256
  flatten_rings: 2
  rounds: 3
  min_angle: 12.0
  min_edge: 0.2
  min_component: 0.01

lited:
  node_rings: 2
  alpha: 1.5
  correspondence_updates: 6
  gauss_newton_steps: 2
  weight_fit: 1.0
  weight_plane: 1.0
  weight_rigid: 100.0
  weight_smooth: 10.0
  relax_floor: 0.25
  max_distance: 0.1
  max_normal_angle: 60.0
  shift_updates: 3
  shift_laplacian: 0.1
  shift_max_distance: 0.02
  shift_damping: 0.01
  min_matched: 0.5
  border_rings: 1
  untangle_rounds: 16
  stages: both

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
