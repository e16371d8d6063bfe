"""Paper §5: the mold box and pouring directions, parting surfaces, silicone pieces,
channels, seals and keys, and the metamolds."""
