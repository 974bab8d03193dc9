$schema: "https://json-schema.org/draft/2020-12/schema"
title: rig.yaml of a capture or calibration session (docs/architecture.md)
type: object
required: [cameras, stereo_pairs, board]
properties:
  name:
    type: string
  frame_rate:
    type: number
    exclusiveMinimum: 0
  cameras:
    type: array
    minItems: 1
    items:
      type: object
      required: [name, role, width, height]
      properties:
        name: {type: string, pattern: "^[A-Za-z0-9_.-]+$"}
        role: {enum: [rgb, ir]}
        width: {type: integer, minimum: 1}
        height: {type: integer, minimum: 1}
        lens: {type: string, description: "free text, e.g. standard or telephoto"}
  stereo_pairs:
    description: IR cameras matched as stereo pairs (left, right)
    type: array
    items:
      type: array
      minItems: 2
      maxItems: 2
      items: {type: string}
  projectors:
    description: random-dot projectors of the IR system
    type: array
    default: []
    items:
      type: object
      required: [name]
      properties:
        name: {type: string}
        position: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
  board:
    description: ChArUco calibration board (lengths in metres)
    type: object
    required: [squares_x, squares_y, square_length, marker_length, dictionary]
    properties:
      squares_x: {type: integer, minimum: 2}
      squares_y: {type: integer, minimum: 2}
      square_length: {type: number, exclusiveMinimum: 0}
      marker_length: {type: number, exclusiveMinimum: 0}
      dictionary: {type: string, pattern: "^DICT_"}
