%YAML 1.1
---
$schema: "http://stsci.edu/schemas/yaml-schema/draft-01"
id: "asdf://wfc3gwcs.org/wfc3gwcs/schemas/polynomial_inverse-1.0.0"
title: >
  Exact inverse of the polynomial step Identity(2) + polynomial
  (Bellini, Anderson & Bedin 2011, PASP 123, 622, Sect. 2; the released routine).
description: |
  A 2-input, 2-output transform: corrected positions (xc, yc) to table-corrected positions
  (u, v) with (u, v) + P(u, v) = (xc, yc), paper convention, solved by Newton's method.
  `polynomial` is the forward polynomial, a standard compound transform
  `(shift | scale) & (shift | scale) | remap_axes | polynomial & polynomial` (normalisation
  u~ = (u - 2048)/2048, v~ = (v - 1025)/1025); in a file holding the forward step too it is
  a YAML alias of the same node, so the inverse reads the forward's coefficients.
  Non-finite inputs have no solution.

allOf:
  - $ref: "http://stsci.edu/schemas/asdf/transform/transform-1.4.0"
  - type: object
    properties:
      polynomial:
        description: The forward normalised polynomial.
        tag: "tag:stsci.edu:asdf/transform/compose-1.*"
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
    required: [polynomial]
    additionalProperties: false
...
