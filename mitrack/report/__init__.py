"""Results: errors against a known truth, tables beside the paper's."""
