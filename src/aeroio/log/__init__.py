"""Flight logs: the canonical in-memory type and what operates on it without knowing its source."""
