"""Figure of the concepts page, drawn from the package when the docs are built."""

from wfc3gwcs.plotting import plot_distortion

plot_distortion("F606W", component="correction", step=256)
