"""Page templates (TOML), installed with the package."""
