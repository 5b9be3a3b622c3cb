"""Figure of the concepts page, drawn from the package when the docs are built."""

from wfc3gwcs.plotting import plot_pointing_residuals

plot_pointing_residuals(step=256)
