"""Studies: trades, the modulus-study lattice, the FE-sensitivity and reanalysis-basis cache,
uncertainty, tuning and the design explorer."""
