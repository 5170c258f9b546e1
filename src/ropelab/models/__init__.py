"""Learned world models: encoders, latent dynamics, losses and the method registry."""

from ropelab.models.base import WorldModel
from ropelab.models.encoders import build_encoder
from ropelab.models.losses import info_nce
from ropelab.models.registry import build_method, method_names

__all__ = ["WorldModel", "build_encoder", "build_method", "info_nce", "method_names"]
