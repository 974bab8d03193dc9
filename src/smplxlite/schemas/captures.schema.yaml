$schema: "https://json-schema.org/draft/2020-12/schema"
description: one row of config/captures.tsv, a (subject, action) capture
type: object
required: [subject, action, capture, calibration, first_frame, last_frame, split]
properties:
  subject:
    type: string
    pattern: "^[A-Za-z0-9_-]+$"
  action:
    type: string
    pattern: "^[A-Za-z0-9_-]+$"
  capture:
    type: string
    minLength: 1
    description: capture folder (its layout is in docs/architecture.md), relative to the working directory or absolute
  calibration:
    type: string
    minLength: 1
    description: calibration session folder (ChArUco views, or intri.yml + extri.yml, or cameras.json)
  first_frame:
    type: string
    pattern: "^[0-9]+$"
    description: first frame number (inclusive)
  last_frame:
    type: string
    pattern: "^[0-9]+$"
    description: last frame number (inclusive)
  split:
    enum: [train, test]
    description: avatar training split of the action
