"""Shared test fixtures: modules in tests/fixtures/ import by name from any test."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "fixtures"))
