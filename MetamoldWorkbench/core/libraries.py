"""The engine's libraries and the versions it runs with: result.json's ``libraries``, and part
of every stage's cache key (core.pipeline.code_digest)."""

#: distribution names, as pip knows them
LIBRARIES = ("numpy", "scipy", "pymeshlab", "pyopencl", "highspy", "libigl", "networkx",
             "manifold3d")


def versions():
    """{distribution: version} of the engine's libraries (None: not installed)."""
    from importlib import metadata
    out = {}
    for name in LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out
