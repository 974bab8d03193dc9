# The simulated detector of the first releases, kept for comparison with the default (config/README.md,
# synthetic.detector): hidden keypoints reported at their true place, confidences that separate seen from hidden,
# no limb swaps, no bias. Pass it after a run's config: --configfile config/config.yaml config/detectors/easy.yaml
synthetic:
  detector:
    occluded_detected: 0.1
    occluded_error: 0.0
    confidence_visible: [8.0, 2.0]
    confidence_occluded: [2.0, 6.0]
    limb_swap: 0.0
    bias: 0.0
    bias_detail: 0.0
