"""ropelab.eval"""
