%YAML 1.1
---
$schema: "http://stsci.edu/schemas/yaml-schema/draft-01"
id: "asdf://wfc3gwcs.org/wfc3gwcs/schemas/solution-1.1.0"
title: >
  The WFC3/UVIS geometric-distortion solution of one filter and one chip
  (Bellini, Anderson & Bedin 2011, PASP 123, 622).
description: |
  The numbers of the solution (polynomial, linear terms) together with the complete model
  chain they define, evaluated with the formulas of the authors' released routine, and
  its provenance.

  `model` maps detector pixels in the astropy/gwcs convention (centre of the first pixel
  at 0) to the meta frame (X, Y) in the paper's convention (centre of pixel (1, 1) at
  (0.5, 0.5)), as `to_paper | table_correction | polynomial_correction | chip_to_meta`:
  the look-up table first, the polynomial at the table-corrected position, then
  X = 2048 + (xc1 + DX - 2048)/SCALE, Y = 2048 + (yc1 + DY - 2048)/SCALE + 200. The two
  correction steps carry their exact inverses (`table_inverse`, `polynomial_inverse`);
  the chain's own inverse is derived from its parts, and its bounding box is the chip.
  Every piece except the look-up table and the two inverses is a standard transform tag.

  Version 1.0.0 (wfc3gwcs 0.1, the paper as printed) is refused on reading. The look-up
  tables of the solution are those of the chain's `lithographic_table` transform (shape
  [18, 38], rows in y and columns in x).

  The reader checks that `model` is the chain these numbers define (same values on a
  set of sample points); a file whose numbers and model disagree is rejected.

definitions:
  coefficients:
    type: array
    minItems: 9
    maxItems: 9
    items:
      type: number

allOf:
  - type: object
    properties:
      filter:
        description: WFC3/UVIS filter, canonical (upper-case) name.
        type: string
        enum: [F225W, F275W, F336W, F390W, F438W, F555W, F606W, F775W, F814W, F850LP]
      chip:
        description: |
          The paper's chip number: 1 = chip[1] = UVIS2 (first SCI extension of an _flt,
          CCDCHIP=2), 2 = chip[2] = UVIS1 (CCDCHIP=1).
        type: integer
        enum: [1, 2]
      polynomial:
        description: |
          Normalised coefficients (pixels), terms u~, v~, u~^2, u~v~, v~^2, u~^3, u~^2v~,
          u~v~^2, v~^3 of the table-corrected position; `a` corrects x, `b` corrects y.
        type: object
        properties:
          a:
            $ref: "#/definitions/coefficients"
          b:
            $ref: "#/definitions/coefficients"
        required: [a, b]
        additionalProperties: false
      linear:
        description: |
          Linear terms (pixels, paper convention; Table 3 / the released routine): dx, dy, A, B, C, D map chip[2]
          into chip[1] (used for chip 2 only); scale, DX, DY put the chip into the meta
          frame.
        type: object
        properties:
          dx: {type: number}
          dy: {type: number}
          A: {type: number}
          B: {type: number}
          C: {type: number}
          D: {type: number}
          scale: {type: number, minimum: 0, exclusiveMinimum: true}
          DX: {type: number}
          DY: {type: number}
        required: [dx, dy, A, B, C, D, scale, DX, DY]
        additionalProperties: false
      model:
        description: |
          The whole chain, detector pixels (astropy convention) -> meta frame (paper
          convention), with its inverse and bounding box.
        tag: "tag:stsci.edu:asdf/transform/compose-1.*"
      provenance:
        type: object
        properties:
          bibcode:
            description: ADS bibcode of the paper that defines the solution.
            type: string
            enum: ["2011PASP..123..622B"]
          source_tables:
            description: Where each part of the solution comes from.
            type: object
            properties:
              polynomial: {type: string}
              linear: {type: string}
              lookup: {type: string}
            required: [polynomial, linear, lookup]
            additionalProperties: false
          table_origin:
            description: |
              Where the look-up tables come from: `released` (the authors' released
              routine), `zero` (none; e.g. the paper's printed numbers), `fitted` (fitted
              from residuals) or `imported`.
            type: string
            enum: [released, zero, fitted, imported]
          form:
            description: The formulas the numbers are meant with.
            type: string
            enum: [released-routine]
          software:
            type: object
            properties:
              name: {type: string}
              version: {type: string}
            required: [name, version]
            additionalProperties: false
          created:
            description: Creation time of the document, ISO 8601, UTC.
            type: string
            pattern: "^[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9]{2}:[0-9]{2}:[0-9]{2}(\\.[0-9]+)?Z$"
          details:
            description: Free-form provenance of the solution object.
            type: object
        required: [bibcode, source_tables, table_origin, form, software, created]
        additionalProperties: false
    required: [filter, chip, polynomial, linear, model, provenance]
    additionalProperties: false
...
