"""ropelab.sim"""
