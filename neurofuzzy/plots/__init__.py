"""Plotting functions; each returns a matplotlib Figure and never calls plt.show()."""
