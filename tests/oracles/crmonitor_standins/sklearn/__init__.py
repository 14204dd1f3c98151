"""Stand-in for scikit-learn: two functions crmonitor.mpr.learning imports by name (see README.md)."""
