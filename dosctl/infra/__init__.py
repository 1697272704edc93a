"""The infrastructure: config files, sweeps, atomic output and tables."""
