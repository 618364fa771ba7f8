"""The integrated model: its blocks and variants, the disturbance sources, `run_simulation`, and the
run-size presets of the notebooks."""
