"""MJCF assets, shipped as package data."""
