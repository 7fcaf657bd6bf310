"""Robots: the description (Robot, presets) and its readers (robot TOML + URDF)."""
