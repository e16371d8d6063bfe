"""FeaturePython proxies. Module paths here are frozen once a saved document names them."""
