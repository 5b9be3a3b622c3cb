%YAML 1.1
---
$schema: "http://stsci.edu/schemas/yaml-schema/draft-01"
id: "asdf://wfc3gwcs.org/wfc3gwcs/schemas/lithographic_table-1.0.0"
title: >
  Look-up-table correction with lithographic discontinuities
  (Bellini, Anderson & Bedin 2011, PASP 123, 622, Sect. 3).
description: |
  A 2-input, 2-output transform: raw detector positions (x, y) in the paper's pixel
  convention (centre of pixel (1, 1) at (0.5, 0.5)) to the corrections (dx, dy), in
  pixels, that are *added* to the position. The detector is cut into zones by the
  lithographic lines; each zone holds a regular set of cells and one grid point per cell
  (at the cell centre, moved to the cell edge where the cell touches a detector edge or a
  line). Values are bilinear between the grid points of the same zone and never
  interpolated across a line; single-cell zones are linear along the other axis only.

  Constraints JSON schema cannot express are checked by the reader: the zone edges are
  finite and strictly increasing, `x_cells`/`y_cells` have one entry per zone, both tables
  have shape `[sum(y_cells), sum(x_cells)]` (rows in y, columns in x) and hold finite
  values.

  The bundled grids (Sect. 3) have x_edges [0.0, 23.5, 698.5, 1373.5, 2048.5, 2723.5,
  3398.5, 4073.5, 4096.0], x_cells [1, 6, 6, 6, 6, 6, 6, 1], y_edges [0.0, 911.0, 2051.0]
  with y_cells [8, 10] (chip 1) or [0.0, 1140.0, 2051.0] with [10, 8] (chip 2): tables of
  shape [18, 38].

examples:
  -
    - A small custom grid (2 x-zones, 1 y-zone; table shape [2, 3])
    - asdf-standard-1.6.0
    - |
        !<asdf://wfc3gwcs.org/wfc3gwcs/tags/lithographic_table-1.0.0>
          grid:
            x_edges: [0.0, 100.0, 250.0]
            x_cells: [1, 2]
            y_edges: [0.0, 50.0]
            y_cells: [2]
          table_x: !core/ndarray-1.1.0
            data: [[0.0, 0.01, -0.02], [0.03, 0.0, 0.01]]
            datatype: float64
            shape: [2, 3]
          table_y: !core/ndarray-1.1.0
            data: [[0.0, 0.0, 0.0], [0.0, -0.01, 0.0]]
            datatype: float64
            shape: [2, 3]
          bounds_error: true
          fill_value: .nan
          inputs: [x, y]
          outputs: [dx, dy]

definitions:
  edges:
    description: |
      Zone edges along one axis, detector edges included, in pixels (paper convention).
      Must be finite and strictly increasing.
    type: array
    minItems: 2
    items:
      type: number
  cells:
    description: Number of cells (and grid points) in each zone, one entry per zone.
    type: array
    minItems: 1
    items:
      type: integer
      minimum: 1
  table:
    description: |
      Corrections at the grid points, pixels, shape [sum(y_cells), sum(x_cells)]
      (rows in y, columns in x); finite values of datatype exactly float64
      (an integer or float32 table is refused, not converted).
    tag: "tag:stsci.edu:asdf/core/ndarray-1.*"
    ndim: 2
    datatype: float64
    exact_datatype: true
  grid:
    description: Geometry of the table (zone edges and cells per zone on each axis).
    type: object
    properties:
      x_edges:
        $ref: "#/definitions/edges"
      x_cells:
        $ref: "#/definitions/cells"
      y_edges:
        $ref: "#/definitions/edges"
      y_cells:
        $ref: "#/definitions/cells"
    required: [x_edges, x_cells, y_edges, y_cells]
    additionalProperties: false

allOf:
  - $ref: "http://stsci.edu/schemas/asdf/transform/transform-1.4.0"
  - type: object
    properties:
      grid:
        $ref: "#/definitions/grid"
      table_x:
        description: Correction in x at each grid point (pixels).
        $ref: "#/definitions/table"
      table_y:
        description: Correction in y at each grid point (pixels).
        $ref: "#/definitions/table"
      bounds_error:
        description: |
          If true, evaluating at a point outside the grid's domain (or non-finite) is an
          error; if false, such points give `fill_value`.
        type: boolean
        default: true
      fill_value:
        description: Output outside the domain when `bounds_error` is false.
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
    required: [grid, table_x, table_y]
    additionalProperties: false
...
