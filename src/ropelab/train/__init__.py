"""ropelab.train"""
