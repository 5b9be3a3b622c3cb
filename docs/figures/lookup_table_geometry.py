"""Figure of the concepts page, drawn from the package when the docs are built."""

from wfc3gwcs.examples import example_solution_with_tables
from wfc3gwcs.plotting import plot_distortion

tables = {c: example_solution_with_tables("F606W", c) for c in (1, 2)}
plot_distortion("F606W", component="table", step=None, solutions=tables, cells=True)
