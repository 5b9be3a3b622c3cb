%YAML 1.1
---
id: asdf://wfc3gwcs.org/wfc3gwcs/manifests/wfc3gwcs-1.1.0
extension_uri: asdf://wfc3gwcs.org/wfc3gwcs/extensions/wfc3gwcs-1.1.0
title: wfc3gwcs extension 1.1.0
description: |-
  Tags for the Bellini, Anderson & Bedin (2011, PASP 123, 622) HST WFC3/UVIS
  geometric-distortion solution, in the form of the authors' released routine: its
  look-up-table model, the exact inverses of its two correction steps and the solution
  document of one filter and chip, and the fast-path chain and WCSs (each wrapping the
  standard object it is made of). Every other piece of the model chain uses the
  standard transform tags. The 1.0.0 tags (wfc3gwcs 0.1, the paper as printed) are
  listed so that files holding them are refused with a clear message.
asdf_standard_requirement:
  gte: 1.5.0
tags:
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/lithographic_table-1.1.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/lithographic_table-1.1.0
  title: Look-up-table correction with lithographic discontinuities.
  description: |-
    Raw positions (x, y), paper convention, to the corrections (dx, dy) in pixels,
    bilinear inside each lithographic zone (Sect. 3), with the released routine's rule
    for points on a line.
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/table_inverse-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/table_inverse-1.0.0
  title: Exact inverse of Identity(2) + lithographic_table.
  description: |-
    Table-corrected positions (u, v) to raw positions (x, y), paper convention.
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/polynomial_inverse-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/polynomial_inverse-1.0.0
  title: Exact inverse of Identity(2) + normalised polynomial.
  description: |-
    Corrected positions (xc, yc) to table-corrected positions (u, v), paper convention.
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/solution-1.1.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/solution-1.1.0
  title: The distortion solution of one filter and one chip, with provenance.
  description: |-
    Filter, chip, polynomial and linear numbers, the complete model chain (released
    routine's formulas) with its inverses, and provenance.
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/fused_chain-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/fused_chain-1.0.0
  title: A distortion chain (or its inverse) evaluated by a fused compiled kernel.
  description: |-
    The composable chain and which kernel evaluates it; read back as the fast path.
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/fast_wcs-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/fast_wcs-1.0.0
  title: A WCS of build_wcs evaluated by fused compiled kernels.
  description: |-
    The plain gwcs WCS of its steps and its metadata; read back as a FastWCS.
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/grid_wcs-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/grid_wcs-1.0.0
  title: A TAN sky grid of output_grid evaluated by compiled kernels.
  description: |-
    The plain gwcs WCS of its steps and its metadata; read back as a GridWCS.
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/lithographic_table-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/lithographic_table-1.0.0
  title: Refused (wfc3gwcs 0.1, paper as printed).
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/correction_inverse-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/correction_inverse-1.0.0
  title: Refused (wfc3gwcs 0.1, paper as printed).
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/solution-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/solution-1.0.0
  title: Refused (wfc3gwcs 0.1, paper as printed).
...
