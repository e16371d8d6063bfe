"""The CONTRACT's checks of a mold from its meshes alone, independent of mold/."""
