"""Plants other than the MuJoCo table (the dissertation's linear models)."""
