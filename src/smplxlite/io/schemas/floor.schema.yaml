$schema: "https://json-schema.org/draft/2020-12/schema"
title: floor.yaml of a calibration session (docs/architecture.md)
description: >-
  Names the board view of charuco/<cam>/<view>.png that shows a ChArUco board lying flat on the studio floor, printed
  face up, where the world's origin is to be; calibration.anchor floor puts the world there, y up
type: object
required: [view]
additionalProperties: false
properties:
  view:
    description: the board view k of charuco/<cam>/<k>.png taken with the board lying on the floor
    type: integer
    minimum: 0
  board:
    description: the floor board when it is not rig.yaml's board (lengths in metres)
    type: object
    required: [squares_x, squares_y, square_length, marker_length, dictionary]
    additionalProperties: false
    properties:
      squares_x: {type: integer, minimum: 2}
      squares_y: {type: integer, minimum: 2}
      square_length: {type: number, exclusiveMinimum: 0}
      marker_length: {type: number, exclusiveMinimum: 0}
      dictionary: {type: string, pattern: "^DICT_"}
