"""Learned world models: encoders, latent dynamics, losses and the method registry."""
