"""The ``tpf-sci`` command line (standard library only until the arguments are checked)."""
