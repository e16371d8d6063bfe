"""The engine's libraries and the versions it runs with: result.json's ``libraries``, and part
of every stage's cache key (core.pipeline.code_digest), and what engine_env.py checks a new
environment imports. Standard library only: engine_env.py runs it outside the environment."""

#: distribution name, as pip knows it -> the module the engine imports
LIBRARIES = {"numpy": "numpy", "scipy": "scipy", "pymeshlab": "pymeshlab",
             "pyopencl": "pyopencl", "highspy": "highspy", "libigl": "igl",
             "networkx": "networkx", "manifold3d": "manifold3d"}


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
