%YAML 1.1
---
$schema: "http://stsci.edu/schemas/yaml-schema/draft-01"
id: "asdf://wfc3gwcs.org/wfc3gwcs/schemas/fused_chain-1.0.0"
title: >
  A distortion chain (or its inverse) of wfc3gwcs evaluated by a fused compiled kernel.
description: |
  The fast path of wfc3gwcs (`wfc3gwcs.fast.FusedChain`, what `distortion_model` returns):
  `chain` is the composable chain itself, a standard compound transform (with the
  package's `lithographic_table` and step inverses), detector pixels (astropy convention)
  to the meta frame (paper convention) for `kind: distortion`, the reverse for
  `kind: distortion_inverse`. A reader with wfc3gwcs fuses `chain` again (same
  sub-models, bit-identical values); a reader without it finds the ordinary compound
  model under `chain`.

allOf:
  - type: object
    properties:
      kind:
        description: Which kernel evaluates the chain.
        enum: [distortion, distortion_inverse]
      chain:
        description: The composable chain, with its inverse and bounding box.
        tag: "tag:stsci.edu:asdf/transform/compose-1.*"
    required: [kind, chain]
    additionalProperties: false
...
