"""Spring networks and their generators."""

from .bipantographic import bipantographic
from .network import NetworkError, SpringNetwork
from .pantographic import chain, pantographic

__all__ = ["NetworkError", "SpringNetwork", "bipantographic", "chain", "pantographic"]
