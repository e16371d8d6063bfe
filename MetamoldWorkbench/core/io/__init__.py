"""Files in and out: mesh formats, STEP, pictures, and OUTDIR (CONTRACT.md)."""
