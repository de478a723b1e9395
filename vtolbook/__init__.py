"""vtolbook."""
