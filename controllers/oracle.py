"""Oracle (next commit)."""
