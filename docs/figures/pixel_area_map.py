"""Figure of the concepts page, drawn from the package when the docs are built."""

from wfc3gwcs.plotting import plot_pixel_area

plot_pixel_area("F606W", step=16)
