# Bellini, Anderson & Bedin (2011), PASP 123, 622 -- bibcode 2011PASP..123..622B
# 'Astrometry and photometry with HST WFC3. II. Improved geometric-distortion
# corrections for 10 filters of the UVIS channel'.
#
# Facts transcribed from the paper; every block names the table it comes from.
# Chip numbering is the paper's: chip 1 = chip[1] = UVIS2 = first SCI extension of
# an _flt/_flc (CCDCHIP=2); chip 2 = chip[2] = UVIS1 (CCDCHIP=1).
# Pixel convention of every position-like number here: the paper's, in which the
# centre of pixel (1,1) is at (0.5, 0.5).
reference:
  bibcode: 2011PASP..123..622B
  authors: Bellini, A.; Anderson, J.; Bedin, L. R.
  journal: PASP 123, 622 (2011)
filters: [F225W, F275W, F336W, F390W, F438W, F555W, F606W, F775W, F814W, F850LP]

polynomial:
  source: Table A (Appendix A, electronic edition), 'Coefficients of the 3rd-order polynomial solution for chip[1] and chip[2] for all the 10 filters'
  note: >-
    Normalised coefficients in pixels: each equals the largest contribution of its term
    over the chip. Terms w = 1..9 are x~, y~, x~^2, x~y~, y~^2, x~^3, x~^2y~, x~y~^2, y~^3 with
    x~ = (x - 2048)/2048 and y~ = (y - 1024)/1024. a_w correct x, b_w correct y; the
    correction is added to the raw position. F225W, F275W and F336W are from Bellini &
    Bedin (2009), repeated in Table A. Table A prints F850LP as 'F850L'.
  terms: [x, y, xx, xy, yy, xxx, xxy, xyy, yyy]
  coefficients:
    F225W:
      chip1:
        a: [0.000, 0.000, 12.120, -6.279, 0.064, 0.176, -0.057, 0.004, 0.035]
        b: [129.230, 1.935, 0.591, 5.553, -3.227, 0.029, 0.033, -0.041, -0.023]
      chip2:
        a: [0.000, 0.000, 12.021, -6.057, 0.001, 0.149, 0.022, 0.061, 0.032]
        b: [140.270, -4.215, 0.773, 5.496, -3.058, 0.156, -0.009, -0.026, 0.028]
    F275W:
      chip1:
        a: [0.000, 0.000, 12.102, -6.284, 0.061, 0.178, -0.056, 0.005, 0.033]
        b: [129.270, 1.925, 0.581, 5.547, -3.241, 0.033, 0.054, -0.041, -0.012]
      chip2:
        a: [0.000, 0.000, 12.016, -6.040, 0.001, 0.144, 0.026, 0.051, 0.032]
        b: [140.285, -4.221, 0.781, 5.493, -3.048, 0.163, 0.007, -0.025, 0.020]
    F336W:
      chip1:
        a: [0.000, 0.000, 12.091, -6.188, 0.065, -0.062, -0.097, 0.016, 0.033]
        b: [129.438, 1.786, 0.676, 5.565, -3.155, 0.004, 0.034, -0.061, 0.016]
      chip2:
        a: [0.000, 0.000, 11.994, -6.135, 0.004, -0.151, 0.074, 0.040, 0.033]
        b: [140.315, -4.322, 0.672, 5.476, -3.152, 0.189, -0.027, 0.005, 0.014]
    F390W:
      chip1:
        a: [0.000, 0.000, 12.058, -6.199, 0.067, 0.042, -0.083, 0.016, 0.050]
        b: [129.364, 1.866, 0.664, 5.551, -3.161, 0.014, 0.026, -0.051, -0.014]
      chip2:
        a: [0.000, 0.000, 11.959, -6.114, -0.007, 0.002, 0.070, 0.074, 0.055]
        b: [140.216, -4.258, 0.720, 5.472, -3.116, 0.177, -0.017, 0.001, 0.022]
    F438W:
      chip1:
        a: [0.000, 0.000, 12.035, -6.234, 0.063, 0.116, -0.051, 0.031, 0.041]
        b: [129.378, 1.897, 0.611, 5.539, -3.161, 0.030, 0.054, -0.033, -0.022]
      chip2:
        a: [0.000, 0.000, 11.974, -6.069, 0.002, 0.061, 0.043, 0.073, 0.056]
        b: [140.276, -4.258, 0.771, 5.492, -3.079, 0.167, 0.027, -0.022, 0.023]
    F555W:
      chip1:
        a: [0.000, 0.000, 12.146, -6.226, 0.062, 0.304, -0.043, 0.023, 0.034]
        b: [129.357, 1.931, 0.579, 5.522, -3.236, 0.032, 0.047, -0.010, 0.005]
      chip2:
        a: [0.000, 0.000, 12.038, -6.037, -0.005, 0.229, -0.014, 0.054, 0.054]
        b: [140.292, -4.185, 0.770, 5.464, -3.034, 0.119, 0.015, -0.019, 0.018]
    F606W:
      chip1:
        a: [0.000, 0.000, 12.044, -6.222, 0.065, 0.183, -0.054, 0.033, 0.023]
        b: [129.384, 1.868, 0.622, 5.526, -3.211, 0.026, 0.080, -0.034, 0.009]
      chip2:
        a: [0.000, 0.000, 11.959, -6.069, 0.001, 0.096, 0.037, 0.076, 0.036]
        b: [140.280, -4.251, 0.762, 5.462, -3.063, 0.156, 0.009, -0.020, 0.049]
    F775W:
      chip1:
        a: [0.000, 0.000, 12.044, -6.204, 0.062, 0.273, -0.052, 0.059, 0.075]
        b: [129.322, 1.946, 0.593, 5.538, -3.171, 0.002, 0.042, 0.006, -0.001]
      chip2:
        a: [0.000, 0.000, 12.022, -6.040, 0.005, 0.139, 0.123, 0.020, 0.032]
        b: [140.167, -4.211, 0.780, 5.530, -2.986, 0.228, 0.002, 0.037, -0.010]
    F814W:
      chip1:
        a: [0.000, 0.000, 12.025, -6.219, 0.065, 0.192, -0.054, 0.047, 0.037]
        b: [129.365, 1.897, 0.618, 5.516, -3.190, 0.037, 0.072, -0.047, -0.004]
      chip2:
        a: [0.000, 0.000, 12.058, -6.084, 0.003, 0.064, 0.091, 0.073, 0.027]
        b: [140.168, -4.275, 0.765, 5.508, -3.089, 0.201, 0.022, 0.042, 0.053]
    F850LP:
      chip1:
        a: [0.000, 0.000, 12.051, -6.236, 0.058, 0.292, -0.046, 0.042, 0.058]
        b: [129.318, 1.940, 0.547, 5.522, -3.243, 0.024, 0.065, -0.050, 0.001]
      chip2:
        a: [0.000, 0.000, 11.981, -5.985, -0.002, 0.194, 0.024, 0.066, 0.039]
        b: [140.299, -4.208, 0.818, 5.510, -2.992, 0.150, 0.027, -0.030, 0.040]
  table2_discrepancies:
    note: >-
      Table 2 (F606W example, Sect. 2) differs from Table A in three places. Table A is
      the adopted source; the Table 2 values are recorded here and not used.
    entries:
      - {filter: F606W, chip: 1, coefficient: b_9, table_A: 0.009, table_2: -0.009}
      - {filter: F606W, chip: 2, coefficient: a_3, table_A: 11.959, table_2: 11.960}
      - {filter: F606W, chip: 2, coefficient: b_7, table_A: 0.009, table_2: -0.009}

linear:
  source: Table 3 (Sect. 5.1), 'Coefficients used to map the coordinate system of chip[2] into the frame of chip[1] for each filter'
  note: >-
    chip[2] -> chip[1]: xc1 = xc2 + dx + A phx + B phy, yc1 = yc2 + dy + C phx + D phy.
    The paper prints phx = (xc2 - 2048)/4096; this package uses phx = (xc2 - 2048)/2048
    and phy = (yc2 - 1024)/2048 (the paper's own near-conformality A ~ D, B ~ -C holds only
    with 2048, and 2048 agrees with the official STScI solution to 0.03 px rms while 4096
    is off by 1.8 px). Both chips then: X = 2048 + SCALE (xc1 - 2048) + DX,
    Y = 1024 + SCALE (yc1 - 1024) + DY + 200 (Sect. 5.2-5.5).
  columns: [dx, dy, A, B, C, D, SCALE, DX, DY]
  values:
    F225W: [-2.024, 2073.362, -12.152, -2.355, 2.306, -12.146, 1.000110, 0.200, 0.405]
    F275W: [-2.001, 2073.354, -12.123, -2.318, 2.310, -12.116, 0.999997, 0.265, 0.120]
    F336W: [-2.023, 2073.383, -12.068, -2.384, 2.367, -12.068, 0.999851, 0.440, -0.495]
    F390W: [-2.001, 2073.411, -12.098, -2.391, 2.397, -12.110, 0.999894, 0.280, -0.455]
    F438W: [-2.003, 2073.402, -12.097, -2.368, 2.367, -12.096, 1.000007, -0.075, -0.510]
    F555W: [-1.996, 2073.434, -12.063, -2.356, 2.360, -12.046, 1.000121, -0.085, -0.535]
    F606W: [-2.020, 2073.410, -12.035, -2.367, 2.363, -12.031, 0.999997, 0.000, 0.000]
    F775W: [-1.975, 2073.409, -11.995, -2.346, 2.339, -11.987, 1.000004, 0.260, -1.470]
    F814W: [-2.048, 2073.463, -12.038, -2.384, 2.387, -12.033, 1.000048, -0.070, -0.390]
    F850LP: [-1.969, 2073.389, -12.027, -2.299, 2.300, -12.017, 1.000158, 0.155, -0.725]

meta_frame:
  source: Sect. 5.4 (absolute scale) and Sect. 5.5 (final meta frame)
  plate_scale_mas_per_pixel: 39.773
  plate_scale_uncertainty_mas_per_pixel: 0.003
  y_offset: 200.0

lookup_tables:
  source: Sect. 3 (geometry only)
  values_published: false
  note: >-
    The paper describes the geometry of the look-up tables but does not print their
    values (they live in the authors' FORTRAN routine and image files). The paper-as-
    printed solution (bundled_solution(..., source="paper")) therefore carries zero
    tables; the released routine's tables are in bellini2011_released.json.
  x_lines: [23.5, 698.5, 1373.5, 2048.5, 2723.5, 3398.5, 4073.5]
  y_line: {chip1: 911.0, chip2: 1140.0}
  detector_size: [4096, 2051]
