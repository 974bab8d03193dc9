"""SMPLX-Lite: multi-view captures of people to a research-grade avatar dataset.

The library behind the Snakemake workflow; it never imports Snakemake. One module or package per stage, named like
the stage (calibration, segmentation, stereo, scan, keypoints2d, triangulation, body_fit, lited; body.lite for the
Lite model transfer; synthetic for the generated captures), and one home per shared concept: `geometry` (the camera
model), `mesh` (mesh connectivity, Laplacians, normals), `io` (file formats), `render`, `metrics`, `settings` (the
config schema and every stage's settings), `logs` (log files and progress), `testing` (known-answer fixtures).
`workflow` holds what only the workflow layer uses. The map of stages and contracts: docs/architecture.md.
"""

__version__ = "0.1.0"
