%YAML 1.1
---
$schema: "http://stsci.edu/schemas/yaml-schema/draft-01"
id: "asdf://wfc3gwcs.org/wfc3gwcs/schemas/table_inverse-1.0.0"
title: >
  Exact inverse of the look-up-table step Identity(2) + lithographic_table
  (Bellini, Anderson & Bedin 2011, PASP 123, 622, Sect. 3; the released routine).
description: |
  A 2-input, 2-output transform: table-corrected positions (u, v) to raw positions (x, y)
  with (x, y) + T(x, y) = (u, v), paper convention (centre of pixel (1, 1) at (0.5, 0.5)),
  solved by Newton's method inside each lithographic zone within reach of (u, v). In an
  overlap at a line the preimage in the zone that owns the line is returned; in a gap the
  mean of the one-sided solutions. Points with no preimage on the chip have no solution.
  `table` is the forward table; in a file holding the forward step too it is a YAML alias
  of the same node.

allOf:
  - $ref: "http://stsci.edu/schemas/asdf/transform/transform-1.4.0"
  - type: object
    properties:
      table:
        description: The forward look-up table.
        tag: "asdf://wfc3gwcs.org/wfc3gwcs/tags/lithographic_table-1.1.0"
      tolerance:
        description: Newton step (pixels) below which a point has converged.
        type: number
        minimum: 0
        exclusiveMinimum: true
        default: 1.0e-10
      max_iterations:
        description: Upper bound on Newton steps.
        type: integer
        minimum: 1
        default: 30
      bounds_error:
        description: |
          If true, points without a solution (see above) are an error; if false they give
          `fill_value`.
        type: boolean
        default: true
      fill_value:
        description: Output for such points when `bounds_error` is false.
        type: number
        default: .nan
      # transform-1.4.0's own properties: without them listed, additionalProperties: false
      # would refuse them.
      name: {type: string}
      inverse: {}
      bounding_box: {}
      fixed: {type: object}
      bounds: {type: object}
      input_units_equivalencies: {type: object}
      inputs:
        type: array
        minItems: 2
        maxItems: 2
      outputs:
        type: array
        minItems: 2
        maxItems: 2
    required: [table]
    additionalProperties: false
...
