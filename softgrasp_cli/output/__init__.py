"""Output: records and their writers (CSV, JSON, JSON Lines)."""
