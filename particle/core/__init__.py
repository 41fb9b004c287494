"""The solver-neutral core: what every solver of the registry shares (a scene's path from TOML to
`summary.json`). It imports no solver and no study (`tests/test_layers.py`)."""
