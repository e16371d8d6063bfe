"""Paper §6: from a file on disk to the meshes the pipeline works on."""
