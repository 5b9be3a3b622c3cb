%YAML 1.1
---
id: asdf://wfc3gwcs.org/wfc3gwcs/manifests/wfc3gwcs-1.0.0
extension_uri: asdf://wfc3gwcs.org/wfc3gwcs/extensions/wfc3gwcs-1.0.0
title: wfc3gwcs extension 1.0.0
description: |-
  Tags for the Bellini, Anderson & Bedin (2011, PASP 123, 622) HST WFC3/UVIS
  geometric-distortion solution: its look-up-table model, the exact inverse of its
  correction and the solution document of one filter and chip. Every other piece of the
  model chain uses the standard transform tags.
asdf_standard_requirement:
  gte: 1.5.0
tags:
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/lithographic_table-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/lithographic_table-1.0.0
  title: Look-up-table correction with lithographic discontinuities.
  description: |-
    Raw positions (x, y), paper convention, to the corrections (dx, dy) in pixels,
    bilinear inside each lithographic zone (Sect. 3).
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/correction_inverse-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/correction_inverse-1.0.0
  title: Exact inverse of x + polynomial + look-up table.
  description: |-
    Corrected positions (xc, yc) to raw positions (x, y), paper convention, by Newton's
    method on the analytic Jacobian.
- tag_uri: asdf://wfc3gwcs.org/wfc3gwcs/tags/solution-1.0.0
  schema_uri: asdf://wfc3gwcs.org/wfc3gwcs/schemas/solution-1.0.0
  title: The distortion solution of one filter and one chip, with provenance.
  description: |-
    Filter, chip, Table A and Table 3 numbers, the complete model chain with its inverse,
    and provenance (bibcode, source tables, table origin, software, creation time).
...
