%YAML 1.1
---
$schema: "http://stsci.edu/schemas/yaml-schema/draft-01"
id: "asdf://wfc3gwcs.org/wfc3gwcs/schemas/grid_wcs-1.0.0"
title: >
  A TAN sky grid of wfc3gwcs.output_grid (detector -> world) evaluated by compiled kernels.
description: |
  `wfc3gwcs.resample.GridWCS`: `wcs` is the plain gwcs WCS of the same steps (gwcs's own tag), so a
  reader without wfc3gwcs finds an ordinary `gwcs.WCS` under `wcs`; a reader with
  wfc3gwcs gets the kernel-evaluated class back (same steps, bit-identical values).
  `wfc3gwcs_meta` is the WCS's `wfc3gwcs_meta` as plain YAML (see docs/asdf.md).

allOf:
  - type: object
    properties:
      wcs:
        description: The WCS's steps as a plain gwcs WCS.
        tag: "tag:stsci.edu:gwcs/wcs-*"
      wfc3gwcs_meta:
        description: The WCS's wfc3gwcs_meta (filter, chip, pointing, provenance, ...).
        type: object
    required: [wcs]
    additionalProperties: false
...
