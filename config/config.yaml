# SMPLX-Lite pipeline configuration. Keys left out take their defaults: every key, its default and meaning are in
# config/README.md (the defaults themselves live in the config schema, src/smplxlite/schemas/config.schema.yaml).
# This file runs the embedded synthetic demo capture with the open body model (no licensed file needed).
captures: config/captures.tsv
frames_per_job: 1
seed: 0
device: auto

synthetic:
  preset: demo
  root: resources/captures/demo

body_model:
  name: anny
