"""Registers the XV-15 plant as ``get_plant("xv15")``."""
from ..plants import register_plant
from .model import XV15Plant

register_plant("xv15", XV15Plant)
