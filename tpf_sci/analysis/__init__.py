"""Analysis and report: contributions, tables, figures, time-domain simulation."""
