%YAML 1.1
---
$schema: "http://stsci.edu/schemas/yaml-schema/draft-01"
id: "asdf://wfc3gwcs.org/wfc3gwcs/schemas/correction_inverse-1.0.0"
title: >
  Exact inverse of the raw-position correction x + polynomial + look-up table
  (Bellini, Anderson & Bedin 2011, PASP 123, 622, Sects. 2-3).
description: |
  A 2-input, 2-output transform: corrected positions (xc, yc) to raw positions (x, y),
  both in the paper's pixel convention (centre of pixel (1, 1) at (0.5, 0.5)). It inverts

      xc = x + sum_w a_w P_w(x~, y~) + table_x(x, y)
      yc = y + sum_w b_w P_w(x~, y~) + table_y(x, y)

  with x~ = (x - 2048)/2048, y~ = (y - 1024)/1024 and P_w the terms x~, y~, x~^2, x~y~,
  y~^2, x~^3, x~^2y~, x~y~^2, y~^3 (Table A order), by Newton's method on the analytic
  Jacobian, to `tolerance` pixels in at most `max_iterations` steps. `table` is the
  forward look-up table (usually a YAML alias of the one in the forward chain).

allOf:
  - $ref: "http://stsci.edu/schemas/asdf/transform/transform-1.4.0"
  - type: object
    properties:
      a:
        description: The 9 Table A coefficients a_w of the forward x correction (pixels).
        type: array
        minItems: 9
        maxItems: 9
        items:
          type: number
      b:
        description: The 9 Table A coefficients b_w of the forward y correction (pixels).
        type: array
        minItems: 9
        maxItems: 9
        items:
          type: number
      table:
        description: The forward look-up table.
        tag: "asdf://wfc3gwcs.org/wfc3gwcs/tags/lithographic_table-1.*"
      tolerance:
        description: Newton step below which a point has converged (pixels).
        type: number
        minimum: 0
        exclusiveMinimum: true
      max_iterations:
        description: Upper bound on Newton steps per pass.
        type: integer
        minimum: 1
      bounds_error:
        description: |
          If true, points without a preimage on the chip (non-finite, off the detector or
          not converged) are an error; if false they give `fill_value`.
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
    required: [a, b, table, tolerance, max_iterations]
    additionalProperties: false
...
