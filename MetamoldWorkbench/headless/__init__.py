"""freecadcmd entry scripts (settings come through environment variables)."""
